"""MPPI costs (critics) exactly as the paper's appendix "Cost Design", summed over k = 0..H.

A critic is called in two stages per control step: ``prepare(state [nx], time)`` computes the
step's references once (on the host), then ``critic(states [N, H+1, nx], actions [N, H, nu])``
returns the cost [N] of every sample, states row 0 being the current state. The k = 0 term is
the same for every sample (a constant per step: it shifts all costs equally and leaves the
MPPI weights unchanged) and is included because the paper's sums start at k = 0.

Every cost is written component by component (``states[..., i]``, ``hypot``, explicit dot
products) rather than with reductions over the last dimension, so it is fast for any memory
layout of ``states``: the fused rollout hands in a feature-major view (samples innermost).

State layouts (``robots/``): diff-drive [x, y, θ, ẋ, ẏ, ω]; quadrotor [p (3), v (3),
q (4, [w, x, y, z])]; mass-spring-damper [x, ẋ]. Angle differences are wrapped to [−π, π).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np
import torch

from adnode_ros.control.mppi.settings import MPPISettings
from adnode_ros.control.paths import PolylinePath
from adnode_ros.robots.spec import get_robot

# diff-drive state indices
DD_XY = slice(0, 2)
DD_THETA = 2
DD_VXY = slice(3, 5)
# quadrotor state indices
QUAD_POS = slice(0, 3)
QUAD_QUAT = slice(6, 10)
LEVEL_QUATERNION = (1.0, 0.0, 0.0, 0.0)  # [w, x, y, z], identity: level, yaw 0
# mass-spring-damper state indices
MSD_X = 0
MSD_V = 1


class Critic(Protocol):
    """What the optimiser calls: ``prepare`` once per step, then the cost per iteration."""

    def prepare(self, state: torch.Tensor, time: float) -> None:
        """Set this step's references from the current state [nx] at ``time`` (s)."""
        ...

    def __call__(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """states [N, H+1, nx], actions [N, H, nu] -> cost [N]."""
        ...


def signed_speed(states: torch.Tensor) -> torch.Tensor:
    """Diff-drive v_k = ‖(ẋ_k, ẏ_k)‖ (m/s) [...], negative when the robot moves backwards
    (velocity against its heading θ_k), for states [..., 6].

    The paper's v_k is the norm alone; with it, reversing away from the goal while facing it
    costs exactly what driving to it costs, and J1 (which has no position term) lets MPPI drive
    off the arena. The sign leaves forward motion, lateral slip included, as the paper has it.
    """
    vx, vy = states[..., DD_VXY.start], states[..., DD_VXY.start + 1]
    theta = states[..., DD_THETA]
    forward = vx * torch.cos(theta) + vy * torch.sin(theta)
    return torch.copysign(torch.hypot(vx, vy), forward)


def _total(terms: list[torch.Tensor]) -> torch.Tensor:
    """terms[0] + terms[1] + … (``sum`` would add a 0 first: one more full-size op)."""
    out = terms[0]
    for t in terms[1:]:
        out = out + t
    return out


def wrap(angle: torch.Tensor) -> torch.Tensor:
    """Angles (rad) wrapped to [−π, π)."""
    return torch.remainder(angle + math.pi, 2.0 * math.pi) - math.pi


class GoalCritic:
    """J1 = Σ_k w_v (v_k − v_ref,k)² + w_θ·f_k·wrap(θ_k − θ_pp,k)², diff-drive goal reaching.

    v_k = ‖(ẋ_k, ẏ_k)‖, negative when reversing (:func:`signed_speed`), and θ_pp,k =
    atan2(y_goal − y_k, x_goal − x_k) as in the paper. The paper has no position term, so the
    approach to the goal comes from two distance-dependent factors of d_k = ‖p_goal − p_k‖:

    * v_ref,k = goal_speed·min(1, d_k / slow_radius): cruise far away, falling linearly to
      zero at the goal, so a robot facing the goal closes the distance exponentially
      (time constant slow_radius / goal_speed) and stops on it.
    * f_k = min(1, d_k / heading_fade_radius): atan2 is ill-defined at the goal and flips by π
      when the robot passes it, so the heading weight fades to zero there. Inside the fade
      radius the term w_θ·d_k/r·wrap(…)² still falls as d_k does, so it acts as a position cost
      that pulls an overshooting robot back (forward or in reverse) instead of spinning it.

    Args:
        goal: (x, y) of the goal, m.
        w_velocity, w_heading: weights (s²/m², 1/rad²).
        goal_speed: m/s.  slow_radius, heading_fade_radius: m.
    """

    def __init__(self, goal: Sequence[float], w_velocity: float, w_heading: float,
                 goal_speed: float, slow_radius: float, heading_fade_radius: float,
                 device: torch.device | str = "cpu", dtype: torch.dtype = torch.float32) -> None:
        self.goal = torch.tensor(tuple(goal), device=device, dtype=dtype)
        if self.goal.shape != (2,):
            raise ValueError(f"a diff-drive goal needs 2 values [x, y], got {tuple(goal)}")
        self.w_velocity = w_velocity
        self.w_heading = w_heading
        self.goal_speed = goal_speed
        self.slow_radius = slow_radius
        self.heading_fade_radius = heading_fade_radius

    @classmethod
    def from_settings(cls, settings: MPPISettings, goal: Sequence[float]) -> GoalCritic:
        """J1 with the weights, device and dtype of ``settings``."""
        return cls(goal, settings.w_velocity, settings.w_heading, settings.goal_speed,
                   settings.slow_radius, settings.heading_fade_radius, settings.torch_device,
                   settings.torch_dtype)

    def prepare(self, state: torch.Tensor, time: float) -> None:
        """Nothing to prepare: the goal is fixed."""

    def __call__(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """states [N, H+1, 6], actions [N, H, 2] -> J1 [N]."""
        dx = self.goal[0] - states[..., DD_XY.start]
        dy = self.goal[1] - states[..., DD_XY.start + 1]
        dist = torch.hypot(dx, dy)
        speed = signed_speed(states)
        v_ref = self.goal_speed * torch.clamp(dist / self.slow_radius, max=1.0)
        theta_pp = torch.atan2(dy, dx)
        fade = torch.clamp(dist / self.heading_fade_radius, max=1.0)
        heading_err = wrap(states[..., DD_THETA] - theta_pp)
        cost = self.w_velocity * (speed - v_ref) ** 2 + self.w_heading * fade * heading_err ** 2
        return cost.sum(dim=-1)


class PathCritic:
    """J2 = Σ_k w_p ‖p_k − p_ref,k‖² + w_v (v_k − v_ref)² + w_θ wrap(θ_k − θ_ref,k)², v_k as
    in :class:`GoalCritic` (signed speed).

    The reference point p_ref,k is the path point v_ref·k·dt (arc length) ahead of the path
    point closest to the current state, θ_ref,k the path heading there (DESIGN.md).

    Args:
        path: the reference path.  horizon: H.  dt: control period, s.
        w_position, w_velocity, w_heading: weights (1/m², s²/m², 1/rad²).
        path_speed: v_ref, m/s.
    """

    def __init__(self, path: PolylinePath, horizon: int, dt: float, w_position: float,
                 w_velocity: float, w_heading: float, path_speed: float,
                 device: torch.device | str = "cpu", dtype: torch.dtype = torch.float32) -> None:
        self.path = path
        self.w_position = w_position
        self.w_velocity = w_velocity
        self.w_heading = w_heading
        self.path_speed = path_speed
        self._ahead = path_speed * dt * np.arange(horizon + 1)  # m, [H+1]
        self.ref_xy = torch.zeros(horizon + 1, 2, device=device, dtype=dtype)
        self.ref_heading = torch.zeros(horizon + 1, device=device, dtype=dtype)

    @classmethod
    def from_settings(cls, settings: MPPISettings, path: PolylinePath) -> PathCritic:
        """J2 with the horizon, weights, device and dtype of ``settings``."""
        return cls(path, settings.horizon, get_robot(settings.robot).dt, settings.w_position,
                   settings.w_velocity, settings.w_heading, settings.path_speed,
                   settings.torch_device, settings.torch_dtype)

    def prepare(self, state: torch.Tensor, time: float) -> None:
        """References [H+1] ahead of the path point closest to ``state`` [6]."""
        s0, _ = self.path.closest(state[DD_XY].detach().cpu().double().numpy())
        s = float(s0) + self._ahead
        self.ref_xy.copy_(torch.from_numpy(self.path.point_at(s)))
        self.ref_heading.copy_(torch.from_numpy(self.path.heading_at(s)))

    def __call__(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """states [N, H+1, 6], actions [N, H, 2] -> J2 [N]."""
        pos_err = ((states[..., DD_XY.start] - self.ref_xy[:, 0]) ** 2
                   + (states[..., DD_XY.start + 1] - self.ref_xy[:, 1]) ** 2)
        speed = signed_speed(states)
        heading_err = wrap(states[..., DD_THETA] - self.ref_heading)
        cost = (self.w_position * pos_err + self.w_velocity * (speed - self.path_speed) ** 2
                + self.w_heading * heading_err ** 2)
        return cost.sum(dim=-1)


class PositionReference(Protocol):
    """A time-indexed position reference (``paths.CircleReference``, ``HoverReference``)."""

    def position(self, t: np.ndarray) -> np.ndarray:
        """times [K] (s) -> positions [K, 3] (m)."""
        ...


class QuadrotorCritic:
    """J3 = Σ_k w_p ‖p_k − p_ref,k‖² + w_q (1 − (q_kᵀ q_ref)²), p_ref,k = p_ref(t + k·dt).

    q_ref is level (the identity by default). The predicted q_k is normalised first, so a
    learned model whose quaternion drifts off the unit sphere cannot lower the cost by growing
    its norm; for unit quaternions this is the paper's term exactly.

    Args:
        reference: p_ref(t).  horizon: H.  dt: control period, s.
        w_position, w_quaternion: weights (1/m², 1).  q_ref: [w, x, y, z].
    """

    def __init__(self, reference: PositionReference, horizon: int, dt: float,
                 w_position: float, w_quaternion: float,
                 q_ref: Sequence[float] = LEVEL_QUATERNION, device: torch.device | str = "cpu",
                 dtype: torch.dtype = torch.float32) -> None:
        self.reference = reference
        self.w_position = w_position
        self.w_quaternion = w_quaternion
        self._step_times = dt * np.arange(horizon + 1)  # s, [H+1]
        self.q_ref = torch.tensor(tuple(q_ref), device=device, dtype=dtype)
        self.ref_pos = torch.zeros(horizon + 1, 3, device=device, dtype=dtype)

    @classmethod
    def from_settings(cls, settings: MPPISettings,
                      reference: PositionReference) -> QuadrotorCritic:
        """J3 with the horizon, weights, device and dtype of ``settings``."""
        return cls(reference, settings.horizon, get_robot(settings.robot).dt,
                   settings.w_position, settings.w_quaternion, device=settings.torch_device,
                   dtype=settings.torch_dtype)

    def prepare(self, state: torch.Tensor, time: float) -> None:
        """Reference positions at ``time`` + k·dt, k = 0..H."""
        self.ref_pos.copy_(torch.from_numpy(self.reference.position(time + self._step_times)))

    def __call__(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """states [N, H+1, 10], actions [N, H, 4] -> J3 [N]."""
        pos = [states[..., QUAD_POS.start + i] for i in range(3)]
        pos_err = _total([(p - self.ref_pos[:, i]) ** 2 for i, p in enumerate(pos)])
        q = [states[..., QUAD_QUAT.start + i] for i in range(4)]
        dot = _total([qi * self.q_ref[i] for i, qi in enumerate(q)])  # q_kᵀ q_ref
        norm_sq = _total([qi * qi for qi in q])  # (q_kᵀ q_ref / ‖q_k‖)² = dot² / ‖q_k‖²
        cost = self.w_position * pos_err + self.w_quaternion * (1.0 - dot * dot / norm_sq)
        return cost.sum(dim=-1)


class MSDCritic:
    """Mass-spring-damper: Σ_k w_p (x_k − x_goal)² + w_v ẋ_k² (DESIGN.md; x_goal = 0 there).

    Args:
        w_position, w_velocity: weights (1/m², s²/m²).  goal: x_goal, m.
    """

    def __init__(self, w_position: float, w_velocity: float, goal: float = 0.0) -> None:
        self.w_position = w_position
        self.w_velocity = w_velocity
        self.goal = goal

    @classmethod
    def from_settings(cls, settings: MPPISettings, goal: float = 0.0) -> MSDCritic:
        """The mass-spring-damper cost with the weights of ``settings``."""
        return cls(settings.w_position, settings.w_velocity, goal)

    def prepare(self, state: torch.Tensor, time: float) -> None:
        """Nothing to prepare: the goal is fixed."""

    def __call__(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """states [N, H+1, 2], actions [N, H, 1] -> cost [N]."""
        cost = (self.w_position * (states[..., MSD_X] - self.goal) ** 2
                + self.w_velocity * states[..., MSD_V] ** 2)
        return cost.sum(dim=-1)
