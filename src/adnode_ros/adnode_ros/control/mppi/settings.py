"""MPPI settings: one frozen dataclass for the optimiser and the cost weights, and the paper's
presets (appendix "Implementation Details of MPC"; the mass-spring-damper values are
docs/architecture.md's).

Each preset is defined once, in ``config/mppi_<preset>.yaml`` (node ``mppi_planner``): the ROS
planner node loads that file and :meth:`MPPISettings.preset` reads it; the reasons for the values
are below.

Cost weights (the paper gives none; the same for every dynamics model of a task), each critic's
own section of the settings (control/mppi/cost_weights.py: ``goal_critic.*``, ``path_critic.*``,
``quadrotor_critic.*``, ``msd_critic.*``):

* Diff-drive goal (J1): ``w_velocity`` = 1 s²/m², ``w_heading`` = 0.5 1/rad². A heading error of
  0.3 rad costs what a speed error of 0.2 m/s costs, so the robot turns toward the goal before it
  speeds up but keeps moving while it corrects small errors. The reference speed is
  ``goal_speed`` = 0.6 m/s, falling linearly inside ``slow_radius`` = 0.3 m to zero at the goal;
  the heading term fades linearly inside ``heading_fade_radius`` = 0.05 m (see
  :class:`~adnode_ros.control.mppi.critics.GoalCritic`). On an analytic unicycle with a 0.18 s
  speed lag, 8 starts on the arena boundary all came within 10 mm in 80–100 steps (of 150).
* Diff-drive path (J2): ``w_position`` = 100 1/m², ``w_velocity`` = 1 s²/m², ``w_heading`` =
  0.5 1/rad²: 1 cm of position error costs what 0.1 m/s of speed error costs, so position
  dominates the tracking RMSE the tables report while the heading term keeps the robot aligned
  with the path; ``path_speed`` = v_ref = 0.3 m/s (docs/architecture.md). The same unicycle drives
  the
  stadium lap at about 5 mm RMSE (w_p = 10: about 11 mm; 1000: no better).
* Quadrotor (J3 plus a velocity term; H 40 and N 4096 as the paper, λ, σ_yaw, the bounds and
  the weights ours). The paper's λ 0.05 and σ [0.25, 0.7, 0.7, 0.7] do not hover even with
  the oracle (sim/quadrotor_torch.py): the summed costs differ by tens between samples, the
  weights collapse (effective sample size 1), each step's best sample adds its noise to the
  warm start and the drone tumbles. Two causes, measured with the oracle at N 1024 on the
  Table 3 (i) hover (vertices 0, 3, 5; hover RMSE over the last second):

  - σ_yaw = 0.7 rad/s: the yaw torque per unit of motor thrust is 0.01 m, so a yaw-rate error
    of 1 rad/s asks about ±7 N per motor; the motors clip and the total thrust jumps (v_z
    0.6 m/s after the 10 warm-up steps at u_f ≈ 0). With σ_yaw 0.7, λ 1 and 10 tumbled and
    λ 100 drifted 0.85 m off; with σ_yaw = 0.1: λ 0.05 → 0.071 m (one vertex tumbled),
    0.1 → 0.053, **0.3 → 0.023**, 1 → 0.050, 3 → 0.107, 10 → 0.42 m (circle at λ 0.3: 0.022).
  - the learned models, trained on body rates within ±1.3 rad/s, u_f within ±2 N and tilts
    mostly below 30° (collect/simulated.py), were asked for 3–5 rad/s and flipped (AD-NODE P1 and
    P2 tens of metres off from vertex 3). Bounds ``action_low`` / ``action_high`` = u_f ±2 N,
    ω_roll, ω_pitch ±2 rad/s, ω_yaw ±0.5 rad/s keep the samples in the data's range (±1 rad/s
    was too tight: vertex 3 oscillated away with AD-NODE P1); ``w_quaternion`` = 5 (a 10 cm
    error costs what a 16° tilt costs) keeps the tilt there (AD-NODE P1, 8 vertices: max tilt
    ≤ 37° against up to 78° with w_q 1, RMSE 0.043 vs 0.046 m); ``w_velocity`` = 0.3 s²/m² on
    ‖v − v_ref‖² (v_ref the reference's velocity, zero for hover) damps the approach (P1, 4
    vertices: 0.065 m without it with one 97° excursion, 0.041 with 0.3; w_v 1 slows the
    oracle's circle, 0.047 against 0.033 m). ``w_position`` = 10 1/m².

  Chosen on the oracle and AD-NODE P1 (then checked on the others, nothing chosen per
  model), 2-core AMD EPYC, no GPU, one torch thread. With these values, Table 3 (i), all 8
  vertices: hover oracle 0.021 m (N 1024), AD-NODE P1 0.043, P2 0.071, fixed NODE 0.074,
  MLP P1 0.49 m (one run 3.1 m off); circle oracle 0.034, P1 0.078, P2 0.100, fixed 0.126 m.
* Mass-spring-damper: ``w_position`` = 100 1/m², ``w_velocity`` = 1 s²/m²: 1 cm of position error
  costs what 0.1 m/s of velocity costs, so the mass settles on the goal without ringing.
* Sphero (Table 4; the paper says its costs are J1 and J2 and gives no MPPI values): the
  diff-drive presets on the Sphero state (the critics read its heading vector), with u_turn
  bounded to ±0.3 rad per step (the robot accepts π/4; u_turn steers
  relative to the measured heading, and the stand-in turns at most about 0.4 rad per step), and
  the temperature and noise chosen once for both models on the in-process Table 4 loop
  (eval/sphero_loop.py, ground-truth state, fixed NODE and AD-NODE P2 pooled, held-out seeds
  10–13 in both layouts, nothing chosen per model; ``scripts/sphero_presets.py``, 2026-12-23,
  AMD EPYC): the candidate with the lowest mean score over both models among those whose median
  effective sample size 1 / Σ w² is at least 10. The diff-drive's λ (0.01 goal, 1e-4 path) left
  MPPI averaging over 1–3 samples on these costs. Goal: λ 0.1, σ (0.1, 0.1) (median ESS 58,
  17.8 mm; λ 0.02–0.2 and σ (0.2, 0.15) tried). Path: λ 1, σ (0.2, 0.1) (median ESS 368,
  22.3 mm; λ 1e-3–1 and σ (0.1, 0.05) tried).
"""

from __future__ import annotations

import dataclasses
import functools
import warnings
from dataclasses import dataclass
from typing import Any

import torch

from adnode_ros.control.mppi.cost_weights import (
    GoalWeights,
    MSDWeights,
    PathWeights,
    QuadrotorWeights,
)
from adnode_ros.robots.registry import get_robot
from adnode_ros.settings import (
    as_flat_params,
    from_ros_params_file,
    package_config_dir,
    setting,
)

#: The ROS node that loads these settings (``config/mppi_<preset>.yaml``).
NODE_NAME = "mppi_planner"
DTYPES = {"float32": torch.float32, "float64": torch.float64}

#: The presets, each defined once: ``config/mppi_<name>.yaml`` (the ``mppi_planner`` params file
#: the node loads; :meth:`MPPISettings.preset` reads the same file).
PRESETS = ("diffdrive_goal", "diffdrive_path", "sphero_goal", "sphero_path", "quadrotor", "msd")


@dataclass(frozen=True)
class MPPISettings:
    """Batched MPPI over a learned (or analytic) dynamics model; defaults = diff-drive goal."""

    robot: str = setting("diffdrive", "platform: diffdrive | sphero | quadrotor | msd")
    horizon: int = setting(20, "H, control steps per sampled sequence")
    num_samples: int = setting(500, "N, sampled control sequences per iteration")
    lambda_: float = setting(1e-2, "temperature λ of the softmax over −cost (cost units)")
    noise_sigma: tuple[float, ...] = setting(
        (0.1, 0.1), "standard deviation of the Gaussian action noise, one per action component "
        "(action units)")
    iterations: int = setting(1, "MPPI iterations per control step (sample, weigh, update)")
    warm_start: bool = setting(True, "start each step from the previous mean shifted by one "
                               "step (else from the nominal action)")
    seed: int = setting(0, "seed of the noise generator")
    device: str = setting("cpu", "torch device: cpu | cuda (falls back to cpu without CUDA)")
    dtype: str = setting("float32", "tensor dtype: float32 | float64")
    action_low: tuple[float, ...] = setting((), "lower action bounds [nu]; empty = robot spec")
    action_high: tuple[float, ...] = setting((), "upper action bounds [nu]; empty = robot spec")
    goal_critic: GoalWeights = setting(GoalWeights(), "J1's weights (goal reaching)")
    path_critic: PathWeights = setting(PathWeights(), "J2's weights (path tracking)")
    quadrotor_critic: QuadrotorWeights = setting(QuadrotorWeights(), "J3's weights (hover, circle)")
    msd_critic: MSDWeights = setting(MSDWeights(), "the mass-spring-damper's cost weights")

    def __post_init__(self) -> None:
        spec = get_robot(self.robot)
        if self.horizon < 1 or self.num_samples < 1 or self.iterations < 1:
            raise ValueError("horizon, num_samples and iterations must be >= 1")
        if not self.lambda_ > 0.0:
            raise ValueError(f"lambda_ must be > 0, got {self.lambda_}")
        if len(self.noise_sigma) != spec.nu or min(self.noise_sigma) < 0.0:
            raise ValueError(f"noise_sigma needs {spec.nu} values >= 0 {spec.action_labels} "
                             f"for {self.robot}, got {self.noise_sigma}")
        if self.dtype not in DTYPES:
            raise ValueError(f"dtype must be one of {', '.join(DTYPES)}, got {self.dtype!r}")
        if self.device.split(":")[0] not in ("cpu", "cuda"):
            raise ValueError(f"device must be cpu or cuda[:index], got {self.device!r}")
        for name in ("action_low", "action_high"):
            value = getattr(self, name)
            if value and len(value) != spec.nu:
                raise ValueError(f"{name} needs {spec.nu} values {spec.action_labels} for "
                                 f"{self.robot}, got {value}")
        low, high = self.bounds
        if any(lo > hi for lo, hi in zip(low, high)):
            raise ValueError(f"action_low {low} exceeds action_high {high}")

    @property
    def bounds(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(low [nu], high [nu]): the overrides, or the robot spec's action bounds."""
        spec = get_robot(self.robot)
        return (self.action_low or spec.action_low, self.action_high or spec.action_high)

    @property
    def torch_dtype(self) -> torch.dtype:
        return DTYPES[self.dtype]

    @property
    def torch_device(self) -> torch.device:
        """``device``, or the CPU (with a warning) when it names CUDA and none is available."""
        if self.device.startswith("cuda") and not torch.cuda.is_available():
            warnings.warn(f"MPPI device {self.device!r} requested but CUDA is not available; "
                          "planning on the CPU", RuntimeWarning, stacklevel=2)
            return torch.device("cpu")
        return torch.device(self.device)

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> MPPISettings:
        """The preset ``name`` (one of :data:`PRESETS`: ``config/mppi_<name>.yaml``) with
        ``overrides``."""
        if name not in PRESETS:
            raise ValueError(f"unknown MPPI preset {name!r}; choose one of {', '.join(PRESETS)}")
        base = _preset_file(name)
        return dataclasses.replace(base, **overrides) if overrides else base

    def as_params(self) -> dict[str, Any]:
        """The settings as ROS parameters by name (each critic's weights ``<critic>.<name>``,
        tuples as lists), e.g. as ``-p`` overrides or to write a params file."""
        return as_flat_params(self)


@functools.cache
def _preset_file(name: str) -> MPPISettings:
    """The preset's params file, read once per process."""
    return from_ros_params_file(MPPISettings, package_config_dir() / f"mppi_{name}.yaml",
                                NODE_NAME)
