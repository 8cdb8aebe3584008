"""MPPI costs (critics) exactly as the paper's appendix "Cost Design", summed over k = 0..H.

A critic is called in two stages per control step: ``prepare(state [nx], time)`` computes the
step's references once (on the host), then ``critic(states [N, H+1, nx], actions [N, H, nu])``
returns the cost [N] of every sample, states row 0 being the current state. The k = 0 term is
the same for every sample (a constant per step: it shifts all costs equally and leaves the
MPPI weights unchanged) and is included because the paper's sums start at k = 0.

Batched planning (B episodes at once, ``optimizer.plan_batch``): each episode's critic prepares
its own references, then :func:`stack_critics` stacks them ([B, 1, …] tensors) into one critic
that takes states [B, N, H+1, nx] and returns [B, N]; a critic class names the tensors it
stacks in ``BATCH_REFERENCES`` (name → singleton dimensions inserted after B, so a reference
broadcasts over the samples and, for a per-step-constant one, the steps).

Every cost is written component by component (``states[..., i]``, ``hypot``, explicit dot
products) rather than with reductions over the last dimension, so it is fast for any memory
layout of ``states``: the fused rollout hands in a feature-major view (samples innermost).

State layouts (``robots/``): diff-drive [x, y, θ, ẋ, ẏ, ω]; Sphero [x, y, cos θ, sin θ, ẋ, ẏ];
quadrotor [p (3), v (3), q (4, [w, x, y, z])]; mass-spring-damper [x, ẋ]. Angle differences are
wrapped to [−π, π). The planar goal and path costs (J1, J2) read position, velocity and heading
through a :class:`PlanarLayout` built from the robot spec, so the diff-drive's angle θ and the
Sphero's unit vector (cos θ, sin θ) share one implementation.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch

from adnode_ros.control.mppi.settings import MPPISettings
from adnode_ros.control.paths import PolylinePath
from adnode_ros.robots.registry import get_robot

# diff-drive state indices
DD_XY = slice(0, 2)
DD_THETA = 2
DD_VXY = slice(3, 5)
#: Robots with planar goal / path costs (J1, J2).
PLANAR_ROBOTS = ("diffdrive", "sphero")
# quadrotor state indices
QUAD_POS = slice(0, 3)
QUAD_VEL = slice(3, 6)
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


@dataclass(frozen=True)
class PlanarLayout:
    """Where a planar robot's state keeps position, world-frame velocity and heading.

    Attributes:
        x, y: position indices (m).  vx, vy: world-frame velocity indices (m/s).
        theta: index of the heading angle θ (rad), or None when the heading is a unit vector.
        cos_sin: (cos θ index, sin θ index) of a heading carried as a unit vector, or None.
    """

    x: int = 0
    y: int = 1
    vx: int = DD_VXY.start
    vy: int = DD_VXY.start + 1
    theta: int | None = DD_THETA
    cos_sin: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        if (self.theta is None) == (self.cos_sin is None):
            raise ValueError("a planar layout has either a heading angle or a heading vector")

    @classmethod
    def for_robot(cls, robot: str) -> PlanarLayout:
        """The layout of ``robot``'s state from its spec (``planar_velocity``,
        ``heading_vector``): diff-drive θ at 2, Sphero (cos θ, sin θ) at (2, 3)."""
        spec = get_robot(robot)
        if robot not in PLANAR_ROBOTS or spec.planar_velocity is None:
            raise ValueError(f"goal and path costs J1 / J2 are for the planar robots "
                             f"({', '.join(PLANAR_ROBOTS)}), not {robot}")
        vx, vy, theta = spec.planar_velocity
        if spec.heading_vector is not None:
            return cls(vx=vx, vy=vy, theta=None, cos_sin=spec.heading_vector)
        return cls(vx=vx, vy=vy, theta=theta)

    def heading(self, states: torch.Tensor) -> torch.Tensor:
        """θ_k (rad) [...] of states [..., nx] (atan2 of the vector: its norm does not
        matter)."""
        if self.cos_sin is None:
            return states[..., self.theta]
        return torch.atan2(states[..., self.cos_sin[1]], states[..., self.cos_sin[0]])

    def forward(self, states: torch.Tensor) -> torch.Tensor:
        """Velocity along the heading, up to a positive factor (only its sign is used) [...]."""
        vx, vy = states[..., self.vx], states[..., self.vy]
        if self.cos_sin is None:
            theta = states[..., self.theta]
            return vx * torch.cos(theta) + vy * torch.sin(theta)
        return vx * states[..., self.cos_sin[0]] + vy * states[..., self.cos_sin[1]]


#: The diff-drive layout [x, y, θ, ẋ, ẏ, ω] (the default of the planar costs).
DIFFDRIVE_LAYOUT = PlanarLayout()


def signed_speed(states: torch.Tensor, layout: PlanarLayout = DIFFDRIVE_LAYOUT) -> torch.Tensor:
    """v_k = ‖(ẋ_k, ẏ_k)‖ (m/s) [...], negative when the robot moves backwards (velocity
    against its heading θ_k), for planar states [..., nx] laid out as ``layout`` says.

    The paper's v_k is the norm alone; with it, reversing away from the goal while facing it
    costs exactly what driving to it costs, and J1 (which has no position term) lets MPPI drive
    off the arena. The sign leaves forward motion, lateral slip included, as the paper has it.
    """
    vx, vy = states[..., layout.vx], states[..., layout.vy]
    return torch.copysign(torch.hypot(vx, vy), layout.forward(states))


def _total(terms: list[torch.Tensor]) -> torch.Tensor:
    """terms[0] + terms[1] + … (``sum`` would add a 0 first: one more full-size op)."""
    out = terms[0]
    for t in terms[1:]:
        out = out + t
    return out


def wrap(angle: torch.Tensor) -> torch.Tensor:
    """Angles (rad) wrapped to [−π, π)."""
    return torch.remainder(angle + math.pi, 2.0 * math.pi) - math.pi


def stack_critics(critics: Sequence[Critic]) -> Critic:
    """One critic for B episodes' ``critics`` (each prepared for its own step): a copy of the
    first whose ``BATCH_REFERENCES`` tensors are the stacked per-episode ones, called on
    states [B, N, H+1, nx] and actions [B, N, H, nu] → cost [B, N]. The critics must be of
    one class built for one task (same weights; only the references may differ)."""
    first = critics[0]
    refs = getattr(type(first), "BATCH_REFERENCES", None)
    if refs is None:
        raise ValueError(f"{type(first).__name__} cannot be batched (no BATCH_REFERENCES)")
    if any(type(c) is not type(first) for c in critics):
        raise ValueError("a batch's critics must be of one class, got "
                         f"{sorted({type(c).__name__ for c in critics})}")
    out = copy.copy(first)
    for name, pad in refs.items():
        t = torch.stack([getattr(c, name) for c in critics])
        setattr(out, name, t.view(t.shape[0], *([1] * pad), *t.shape[1:]))
    return out


class GoalCritic:
    """J1 = Σ_k w_v (v_k − v_ref,k)² + w_θ·f_k·wrap(θ_k − θ_pp,k)², planar goal reaching
    (diff-drive, Sphero).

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
        layout: where the state keeps position, velocity and heading (default diff-drive;
            :meth:`PlanarLayout.for_robot` gives the Sphero's).
    """

    BATCH_REFERENCES = {"goal": 2}

    def __init__(self, goal: Sequence[float], w_velocity: float, w_heading: float,
                 goal_speed: float, slow_radius: float, heading_fade_radius: float,
                 device: torch.device | str = "cpu", dtype: torch.dtype = torch.float32,
                 layout: PlanarLayout = DIFFDRIVE_LAYOUT) -> None:
        self.goal = torch.tensor(tuple(goal), device=device, dtype=dtype)
        if self.goal.shape != (2,):
            raise ValueError(f"a planar goal needs 2 values [x, y], got {tuple(goal)}")
        self.layout = layout
        self.w_velocity = w_velocity
        self.w_heading = w_heading
        self.goal_speed = goal_speed
        self.slow_radius = slow_radius
        self.heading_fade_radius = heading_fade_radius

    @classmethod
    def from_settings(cls, settings: MPPISettings, goal: Sequence[float]) -> GoalCritic:
        """J1 with ``settings.goal_critic``'s weights and the device and dtype of ``settings``."""
        w = settings.goal_critic
        return cls(goal, w.w_velocity, w.w_heading, w.goal_speed, w.slow_radius,
                   w.heading_fade_radius, settings.torch_device, settings.torch_dtype,
                   PlanarLayout.for_robot(settings.robot))

    def prepare(self, state: torch.Tensor, time: float) -> None:
        """Nothing to prepare: the goal is fixed."""

    def __call__(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """states [N, H+1, nx], actions [N, H, 2] -> J1 [N]."""
        lay = self.layout
        dx = self.goal[..., 0] - states[..., lay.x]
        dy = self.goal[..., 1] - states[..., lay.y]
        dist = torch.hypot(dx, dy)
        speed = signed_speed(states, lay)
        v_ref = self.goal_speed * torch.clamp(dist / self.slow_radius, max=1.0)
        theta_pp = torch.atan2(dy, dx)
        fade = torch.clamp(dist / self.heading_fade_radius, max=1.0)
        heading_err = wrap(lay.heading(states) - theta_pp)
        cost = self.w_velocity * (speed - v_ref) ** 2 + self.w_heading * fade * heading_err ** 2
        return cost.sum(dim=-1)


class PathCritic:
    """J2 = Σ_k w_p ‖p_k − p_ref,k‖² + w_v (v_k − v_ref)² + w_θ wrap(θ_k − θ_ref,k)², v_k as
    in :class:`GoalCritic` (signed speed).

    The reference point p_ref,k is the path point v_ref·k·dt (arc length) ahead of the path
    point closest to the current state, θ_ref,k the path heading there (docs/architecture.md).

    Args:
        path: the reference path.  horizon: H.  dt: control period, s.
        w_position, w_velocity, w_heading: weights (1/m², s²/m², 1/rad²).
        path_speed: v_ref, m/s.
        layout: where the state keeps position, velocity and heading (default diff-drive).
    """

    BATCH_REFERENCES = {"ref_xy": 1, "ref_heading": 1}

    def __init__(self, path: PolylinePath, horizon: int, dt: float, w_position: float,
                 w_velocity: float, w_heading: float, path_speed: float,
                 device: torch.device | str = "cpu", dtype: torch.dtype = torch.float32,
                 layout: PlanarLayout = DIFFDRIVE_LAYOUT) -> None:
        self.path = path
        self.layout = layout
        self.w_position = w_position
        self.w_velocity = w_velocity
        self.w_heading = w_heading
        self.path_speed = path_speed
        self._ahead = path_speed * dt * np.arange(horizon + 1)  # m, [H+1]
        self.ref_xy = torch.zeros(horizon + 1, 2, device=device, dtype=dtype)
        self.ref_heading = torch.zeros(horizon + 1, device=device, dtype=dtype)

    @classmethod
    def from_settings(cls, settings: MPPISettings, path: PolylinePath) -> PathCritic:
        """J2 with ``settings.path_critic``'s weights and the horizon, device and dtype of
        ``settings``."""
        w = settings.path_critic
        return cls(path, settings.horizon, get_robot(settings.robot).dt, w.w_position,
                   w.w_velocity, w.w_heading, w.path_speed, settings.torch_device,
                   settings.torch_dtype, PlanarLayout.for_robot(settings.robot))

    def prepare(self, state: torch.Tensor, time: float) -> None:
        """References [H+1] ahead of the path point closest to ``state`` [nx]."""
        xy = state[[self.layout.x, self.layout.y]]
        s0, _ = self.path.closest(xy.detach().cpu().double().numpy())
        s = float(s0) + self._ahead
        self.ref_xy.copy_(torch.from_numpy(self.path.point_at(s)))
        self.ref_heading.copy_(torch.from_numpy(self.path.heading_at(s)))

    def __call__(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """states [N, H+1, nx], actions [N, H, 2] -> J2 [N]."""
        lay = self.layout
        pos_err = ((states[..., lay.x] - self.ref_xy[..., 0]) ** 2
                   + (states[..., lay.y] - self.ref_xy[..., 1]) ** 2)
        speed = signed_speed(states, lay)
        heading_err = wrap(lay.heading(states) - self.ref_heading)
        cost = (self.w_position * pos_err + self.w_velocity * (speed - self.path_speed) ** 2
                + self.w_heading * heading_err ** 2)
        return cost.sum(dim=-1)


class PositionReference(Protocol):
    """A time-indexed position reference (``paths.CircleReference``, ``HoverReference``)."""

    def position(self, t: np.ndarray) -> np.ndarray:
        """times [K] (s) -> positions [K, 3] (m)."""
        ...


class QuadrotorCritic:
    """J3 = Σ_k w_p ‖p_k − p_ref,k‖² + w_q (1 − (q_kᵀ q_ref)²) [+ w_v ‖v_k − v_ref,k‖²],
    p_ref,k = p_ref(t + k·dt).

    q_ref is level (the identity by default). The predicted q_k is normalised first, so a
    learned model whose quaternion drifts off the unit sphere cannot lower the cost by growing
    its norm; for unit quaternions this is the paper's term exactly. The velocity term is ours
    (the paper's J3 has none; w_v = 0 leaves J3 as the paper writes it): v_ref,k is the
    reference's velocity, a central difference of p_ref over ±``VELOCITY_STEP_S`` (zero for a
    hover goal), so it damps the approach without slowing a tracked circle.

    Args:
        reference: p_ref(t).  horizon: H.  dt: control period, s.
        w_position, w_quaternion: weights (1/m², 1).  q_ref: [w, x, y, z].
        w_velocity: weight of the speed error (s²/m²).
    """

    #: Half-width (s) of the central difference giving the reference velocity.
    VELOCITY_STEP_S = 1e-3
    BATCH_REFERENCES = {"ref_pos": 1, "ref_vel": 1, "q_ref": 2}

    def __init__(self, reference: PositionReference, horizon: int, dt: float,
                 w_position: float, w_quaternion: float,
                 q_ref: Sequence[float] = LEVEL_QUATERNION, device: torch.device | str = "cpu",
                 dtype: torch.dtype = torch.float32, w_velocity: float = 0.0) -> None:
        self.reference = reference
        self.w_position = w_position
        self.w_quaternion = w_quaternion
        self.w_velocity = w_velocity
        self._step_times = dt * np.arange(horizon + 1)  # s, [H+1]
        self.q_ref = torch.tensor(tuple(q_ref), device=device, dtype=dtype)
        self.ref_pos = torch.zeros(horizon + 1, 3, device=device, dtype=dtype)
        self.ref_vel = torch.zeros(horizon + 1, 3, device=device, dtype=dtype)

    @classmethod
    def from_settings(cls, settings: MPPISettings,
                      reference: PositionReference) -> QuadrotorCritic:
        """J3 with ``settings.quadrotor_critic``'s weights and the horizon, device and dtype of
        ``settings``."""
        w = settings.quadrotor_critic
        return cls(reference, settings.horizon, get_robot(settings.robot).dt, w.w_position,
                   w.w_quaternion, device=settings.torch_device, dtype=settings.torch_dtype,
                   w_velocity=w.w_velocity)

    def prepare(self, state: torch.Tensor, time: float) -> None:
        """Reference positions (and, with w_v > 0, velocities) at ``time`` + k·dt, k = 0..H."""
        times = time + self._step_times
        self.ref_pos.copy_(torch.from_numpy(self.reference.position(times)))
        if self.w_velocity > 0.0:
            h = self.VELOCITY_STEP_S
            ahead, behind = self.reference.position(times + h), self.reference.position(times - h)
            self.ref_vel.copy_(torch.from_numpy((ahead - behind) / (2.0 * h)))

    def __call__(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """states [N, H+1, 10], actions [N, H, 4] -> J3 [N]."""
        pos = [states[..., QUAD_POS.start + i] for i in range(3)]
        pos_err = _total([(p - self.ref_pos[..., i]) ** 2 for i, p in enumerate(pos)])
        q = [states[..., QUAD_QUAT.start + i] for i in range(4)]
        dot = _total([qi * self.q_ref[..., i] for i, qi in enumerate(q)])  # q_kᵀ q_ref
        norm_sq = _total([qi * qi for qi in q])  # (q_kᵀ q_ref / ‖q_k‖)² = dot² / ‖q_k‖²
        cost = self.w_position * pos_err + self.w_quaternion * (1.0 - dot * dot / norm_sq)
        if self.w_velocity > 0.0:
            vel = [states[..., QUAD_VEL.start + i] for i in range(3)]
            cost = cost + self.w_velocity * _total(
                [(v - self.ref_vel[..., i]) ** 2 for i, v in enumerate(vel)])
        return cost.sum(dim=-1)


class MSDCritic:
    """Mass-spring-damper: Σ_k w_p (x_k − x_goal)² + w_v ẋ_k² (docs/architecture.md; x_goal = 0
    there).

    Args:
        w_position, w_velocity: weights (1/m², s²/m²).  goal: x_goal, m.
    """

    BATCH_REFERENCES: dict[str, int] = {}   # one task: one goal for every episode

    def __init__(self, w_position: float, w_velocity: float, goal: float = 0.0) -> None:
        self.w_position = w_position
        self.w_velocity = w_velocity
        self.goal = goal

    @classmethod
    def from_settings(cls, settings: MPPISettings, goal: float = 0.0) -> MSDCritic:
        """The mass-spring-damper cost with ``settings.msd_critic``'s weights."""
        return cls(settings.msd_critic.w_position, settings.msd_critic.w_velocity, goal)

    def prepare(self, state: torch.Tensor, time: float) -> None:
        """Nothing to prepare: the goal is fixed."""

    def __call__(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """states [N, H+1, 2], actions [N, H, 1] -> cost [N]."""
        cost = (self.w_position * (states[..., MSD_X] - self.goal) ** 2
                + self.w_velocity * states[..., MSD_V] ** 2)
        return cost.sum(dim=-1)
