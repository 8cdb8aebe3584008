"""Training / test data collection: the paper's policies, run on a simulator, written as a bag.

``collect(robot, out_path, n_trajectories, seed)`` runs the simulator directly (no ROS graph)
and writes the topics the live graph carries, stamped with sim time: ``/sim/ground_truth``
(Odometry), ``/sim/env_factors`` (JointState), the command (``/cmd_vel`` Twist or ``/cmd``
TwistStamped) and ``/cmd_applied`` (TwistStamped, the clipped action actually applied). Each
trajectory has ``steps`` state-action pairs plus its last state; trajectories follow each other
on one sim-time axis, each starting ``EPISODE_GAP_S`` after the previous one ends
(docs/architecture.md,
"Episodes").

Policies (paper, "Data Collection"; the numbers are ours where the paper gives none):

* diff-drive: a grid of initial poses (x, y in the arena, headings), one uniform random action
  held for the whole trajectory, alternating over the training textures (uniform non-slippery
  and slippery); the test set shifts the grid by half a cell and draws actions from a narrower
  range.
* quadrotor: random initial states near hover (small attitude and velocity, any yaw) and
  random actions around hover re-drawn every few steps, under a constant x-wind
  d_x ~ U[−1, 1] N per trajectory; the test set uses other initial ranges, action ranges and
  hold lengths.
* mass-spring-damper: masses U[2, 8] kg, random initial states and random forces re-drawn every
  few steps; the test set uses other ranges and hold lengths.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from adnode_ros.collect.step_writer import StepWriter
from adnode_ros.data.bag_io import BagWriter
from adnode_ros.data.windows import Trajectory, WindowSet, make_windows
from adnode_ros.robots import RobotSpec, get_robot
from adnode_ros.robots.msd import TRAIN_MASS_RANGE
from adnode_ros.sim.base import Simulator, make_simulator
from adnode_ros.sim.wind_fields import make_wind
from adnode_ros.stamps import EPISODE_GAP_S, NS_PER_S

#: State-action pairs per trajectory (paper).
STEPS_PER_TRAJECTORY = 50
#: Seed-sequence stream keys, so the test set differs from the training set at equal seeds.
TRAIN_STREAM, TEST_STREAM = 0, 1


@dataclass(frozen=True)
class Plan:
    """One trajectory to run: the simulator, its reset seed, the initial state [nx] and the
    actions [T, nu]."""

    sim: Simulator
    reset_seed: int
    initial_state: np.ndarray
    actions: np.ndarray


#: A policy makes the plan of trajectory ``index`` from a generator (deterministic per seed).
Policy = Callable[[int, np.random.Generator], Plan]


def _held_uniform(rng: np.random.Generator, steps: int, hold: int, low: np.ndarray,
                  high: np.ndarray) -> np.ndarray:
    """Actions [steps, nu] drawn U[low, high] and held for ``hold`` steps each."""
    n_draws = -(-steps // hold)
    draws = rng.uniform(low, high, size=(n_draws, len(low)))
    return np.repeat(draws, hold, axis=0)[:steps]


# ---------------------------------------------------------------------------------------------
# diff-drive


@dataclass(frozen=True)
class DiffDrivePolicy:
    """Grid of initial poses, one random action held per trajectory, per training texture.

    Trajectory i runs on ``textures[i % len(textures)]`` from grid pose ``i // len(textures)``
    (cycling): ``grid_points``² positions evenly spaced in [−grid_half_width, grid_half_width]²
    m (shifted by ``grid_offset`` cells) times ``headings`` headings evenly spaced in [−π, π)
    (shifted by ``grid_offset`` of a heading step). The action is U[action_scale · bounds],
    held for the whole trajectory as in the paper (``action_hold`` 0), or re-drawn every
    ``action_hold`` steps: models trained on held actions predict poorly under MPPI's
    step-to-step changes (measured: MPPI with such a model stalls ~0.15 m from the goal, one
    trained on actions re-drawn every 5 steps reaches it; see models/README.md). With
    ``camera`` the simulators render the overhead camera, so :func:`collect` can record
    ``/robot/odom`` through the camera pipeline too.
    """

    textures: tuple[str, ...] = ("non_slippery", "slippery")
    grid_half_width: float = 0.6
    grid_points: int = 4
    headings: int = 4
    grid_offset: float = 0.0
    action_scale: float = 1.0
    steps: int = STEPS_PER_TRAJECTORY
    action_hold: int = 0
    camera: bool = False

    def grid(self) -> np.ndarray:
        """Initial poses [grid_points² · headings, 3] (x m, y m, θ rad)."""
        cell = 2.0 * self.grid_half_width / self.grid_points
        xs = -self.grid_half_width + (np.arange(self.grid_points) + 0.5 + self.grid_offset) * cell
        ths = -np.pi + (np.arange(self.headings) + self.grid_offset) * 2.0 * np.pi / self.headings
        return np.array([(x, y, th) for x in xs for y in xs for th in ths])

    def make(self, spec: RobotSpec) -> Policy:
        sims = {t: make_simulator("diffdrive", field=t, camera=self.camera)
                for t in self.textures}
        grid = self.grid()
        low = self.action_scale * np.asarray(spec.action_low)
        high = self.action_scale * np.asarray(spec.action_high)

        def plan(index: int, rng: np.random.Generator) -> Plan:
            texture = self.textures[index % len(self.textures)]
            pose = grid[(index // len(self.textures)) % len(grid)]
            if self.action_hold > 0:
                actions = _held_uniform(rng, self.steps, self.action_hold, low, high)
            else:
                actions = np.tile(rng.uniform(low, high), (self.steps, 1))
            return Plan(sims[texture], int(rng.integers(2**31)), pose, actions)
        return plan


# ---------------------------------------------------------------------------------------------
# quadrotor


def quat_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Unit quaternion [w, x, y, z] of intrinsic z-y-x Euler angles (rad)."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


@dataclass(frozen=True)
class QuadrotorPolicy:
    """Random initial states near hover and random actions around hover under a constant wind.

    Initial position U[±position_range] m per axis, velocity U[±velocity_range] m/s, roll and
    pitch U[±tilt_range] rad, yaw U[−π, π). Actions U[±(thrust_range, rate_range)] (N, rad/s;
    u_f = 0 is hover) re-drawn every ``hold_steps``. Wind d_x ~ U[wind_x_range] N (the paper's
    training winds); d_y ~ U[wind_y_range], d_z ~ U[wind_z_range] N, drawn only when their
    range is not the default (0, 0), so an x-only policy draws exactly what it always did.
    """

    wind_x_range: tuple[float, float] = (-1.0, 1.0)
    wind_y_range: tuple[float, float] = (0.0, 0.0)
    wind_z_range: tuple[float, float] = (0.0, 0.0)
    position_range: float = 0.5
    velocity_range: float = 0.5
    tilt_range: float = 0.2
    thrust_range: float = 2.0
    rate_range: tuple[float, float, float] = (1.0, 1.0, 0.5)
    hold_steps: int = 5
    steps: int = STEPS_PER_TRAJECTORY

    def make(self, spec: RobotSpec) -> Policy:
        high = np.array([self.thrust_range, *self.rate_range])

        def plan(index: int, rng: np.random.Generator) -> Plan:
            wind = [float(rng.uniform(*self.wind_x_range))]
            wind += [float(rng.uniform(*r)) if r != (0.0, 0.0) else 0.0
                     for r in (self.wind_y_range, self.wind_z_range)]
            q = quat_from_euler(*rng.uniform(-self.tilt_range, self.tilt_range, 2),
                                rng.uniform(-np.pi, np.pi))
            state = np.concatenate([rng.uniform(-self.position_range, self.position_range, 3),
                                    rng.uniform(-self.velocity_range, self.velocity_range, 3),
                                    q])
            actions = _held_uniform(rng, self.steps, self.hold_steps, -high, high)
            if wind[1:] == [0.0, 0.0]:
                sim = make_simulator("quadrotor", wind="constant", wind_x=wind[0])
            else:
                sim = make_simulator("quadrotor", wind=make_wind("constant", force=wind),
                                     wind_x=0.0)
            return Plan(sim, int(rng.integers(2**31)), state, actions)
        return plan


# ---------------------------------------------------------------------------------------------
# mass-spring-damper


@dataclass(frozen=True)
class MsdPolicy:
    """Masses U[mass_range] kg, initial x U[±position_range] m and ẋ U[±velocity_range] m/s,
    forces U[±force_range] N re-drawn every ``hold_steps``."""

    mass_range: tuple[float, float] = TRAIN_MASS_RANGE
    position_range: float = 1.0
    velocity_range: float = 1.0
    force_range: float = 10.0
    hold_steps: int = 5
    steps: int = STEPS_PER_TRAJECTORY

    def make(self, spec: RobotSpec) -> Policy:
        def plan(index: int, rng: np.random.Generator) -> Plan:
            sim = make_simulator("msd", mass=float(rng.uniform(*self.mass_range)))
            state = np.array([rng.uniform(-self.position_range, self.position_range),
                              rng.uniform(-self.velocity_range, self.velocity_range)])
            forces = _held_uniform(rng, self.steps, self.hold_steps,
                                   np.array([-self.force_range]), np.array([self.force_range]))
            return Plan(sim, int(rng.integers(2**31)), state, forces)
        return plan


#: The training and test-set policies of each robot.
POLICIES: dict[str, dict[bool, DiffDrivePolicy | QuadrotorPolicy | MsdPolicy]] = {
    "diffdrive": {False: DiffDrivePolicy(),
                  True: DiffDrivePolicy(grid_offset=0.5, action_scale=0.8)},
    "quadrotor": {False: QuadrotorPolicy(),
                  True: QuadrotorPolicy(position_range=0.3, velocity_range=0.3, tilt_range=0.15,
                                        thrust_range=1.5, rate_range=(0.8, 0.8, 0.4),
                                        hold_steps=3)},
    "msd": {False: MsdPolicy(),
            True: MsdPolicy(position_range=0.5, velocity_range=1.5, force_range=8.0,
                            hold_steps=3)},
}


# ---------------------------------------------------------------------------------------------
# running and writing


def collect(robot: str, out_path: str | Path, n_trajectories: int, seed: int,
            test_set: bool = False, policy: Policy | None = None,
            split_duration_s: float | None = None, progress: bool = True,
            camera: bool = False) -> Path:
    """Run ``n_trajectories`` of ``robot``'s collection policy (``POLICIES[robot][test_set]``
    unless ``policy`` is given) and write them as a bag at ``out_path`` (must not exist).

    With ``camera`` (diff-drive; the policy's simulators must render, ``DiffDrivePolicy(
    camera=True)``), every control step's frames also go through the blob tracker and the state
    estimator (:class:`~adnode_ros.perception.pipeline.CameraPipeline`, the graph's classes) and
    the estimated states are written to ``/robot/odom`` beside the ground truth, so one bag
    gives prediction errors on estimated and on true states.

    Deterministic for a seed; the test set draws from another stream of the same seed.
    Returns the bag folder.
    """
    if n_trajectories < 1:
        raise ValueError(f"n_trajectories must be >= 1, got {n_trajectories}")
    spec = get_robot(robot)
    plan_of = policy if policy is not None else POLICIES[robot][test_set].make(spec)
    rng = np.random.default_rng([seed, TEST_STREAM if test_set else TRAIN_STREAM])
    step_ns, gap_ns = round(spec.dt * NS_PER_S), round(EPISODE_GAP_S * NS_PER_S)
    if camera and robot != "diffdrive":
        raise ValueError(f"camera collection needs the diff-drive camera, not {robot!r}")
    out = Path(out_path)
    with BagWriter(out, robot=spec.name, split_duration_s=split_duration_s) as bag:
        writer = StepWriter(bag, spec, ["truth", "env", "command", "applied"]
                            + (["odom"] if camera else []))
        start_ns = 0
        kind = "test" if test_set else "training"
        for index in tqdm(range(n_trajectories), desc=f"collecting {robot} {kind} data",
                          unit="traj", disable=not progress):
            plan = plan_of(index, rng)
            state = plan.sim.reset(plan.reset_seed, plan.initial_state)
            pipeline = _CameraRecorder(writer, plan.sim, start_ns, step_ns) if camera \
                else None
            for k, command in enumerate(plan.actions):
                stamp = start_ns + k * step_ns
                writer.truth(stamp, state)
                writer.env(stamp, plan.sim.env_factors())
                applied = writer.command(stamp, command)
                if pipeline is None:
                    state = plan.sim.step(applied)
                else:
                    state = plan.sim.step(applied, render_frames=pipeline.frames_per_step)
                    pipeline.frames(k, plan.sim.last_frames)
            end_ns = start_ns + len(plan.actions) * step_ns
            writer.truth(end_ns, state)
            writer.env(end_ns, plan.sim.env_factors())
            start_ns = end_ns + gap_ns
    return out


class _CameraRecorder:
    """Writes ``/robot/odom`` from one trajectory's frames through a fresh camera pipeline
    (its first frame, the reset pose, at construction)."""

    def __init__(self, writer: StepWriter, sim: Simulator, start_ns: int,
                 step_ns: int) -> None:
        from adnode_ros.perception.pipeline import CameraPipeline

        if getattr(sim, "_renderer", None) is None:
            raise ValueError("camera collection needs a rendering simulator "
                             "(DiffDrivePolicy(camera=True))")
        self.writer, self.start_ns, self.step_ns = writer, start_ns, step_ns
        self.frames_per_step = sim.frames_per_step
        self.pipeline = CameraPipeline(sim.camera_info())
        self._feed(start_ns, sim.render())

    def _feed(self, stamp_ns: int, image: np.ndarray) -> None:
        state = self.pipeline.frame(stamp_ns, image)
        if state is not None:
            self.writer.odometry(stamp_ns, state)

    def frames(self, k: int, frames: list[tuple[float, np.ndarray]]) -> None:
        """The frames rendered during control step ``k`` (the last one at step k+1's stamp)."""
        n = len(frames)
        for i, (_, image) in enumerate(frames):
            self._feed(self.start_ns + k * self.step_ns + round((i + 1) * self.step_ns / n),
                       image)


def training_policy_windows(robot: str, n_trajectories: int, history_len: int,
                            seed) -> WindowSet:
    """One-step windows (:func:`~adnode_ros.data.windows.make_windows`, horizon 1) of
    ``n_trajectories`` runs of ``robot``'s training collection policy, simulated without a bag
    (stamps are the control steps). Deterministic for ``seed`` (any
    ``numpy.random.default_rng`` seed)."""
    if n_trajectories < 1:
        raise ValueError(f"n_trajectories must be >= 1, got {n_trajectories}")
    spec = get_robot(robot)
    plan_of = POLICIES[robot][False].make(spec)
    rng = np.random.default_rng(seed)
    step_ns = round(spec.dt * NS_PER_S)
    trajectories = []
    for index in range(n_trajectories):
        plan = plan_of(index, rng)
        states = [plan.sim.reset(plan.reset_seed, plan.initial_state)]
        envs, applied = [plan.sim.env_factors()], []
        for command in plan.actions:
            applied.append(spec.clip_action(command))
            states.append(plan.sim.step(applied[-1]))
            envs.append(plan.sim.env_factors())
        trajectories.append(Trajectory(np.array(states), np.array(applied), np.array(envs),
                                       np.arange(len(states)) * step_ns))
    return make_windows(trajectories, history_len, 1)
