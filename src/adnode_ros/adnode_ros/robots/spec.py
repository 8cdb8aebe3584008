"""The :class:`RobotSpec` every platform module provides, and the registry of platforms."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class RobotSpec:
    """What the rest of the code needs to know about one platform.

    Attributes:
        name: registry name (``diffdrive``, ``quadrotor``, ``msd``, ``sphero``).
        state_labels: names of the state components, in order (nx of them).
        action_labels: names of the action components (nu of them).
        action_low / action_high: action bounds, shape [nu].
        safe_action: the command held when inputs are bad (zero velocity / hover), shape [nu].
        dt: control period in seconds.
        env_factor_labels: labels of ``/sim/env_factors`` (ne of them).
        history_len: M, the number of past (state, action) pairs the adaptive module sees.
        command_topic: ``/cmd_vel`` (geometry_msgs/Twist) or ``/cmd`` (TwistStamped).
        state_to_odom: state [nx] -> (position [3], quaternion xyzw [4], linear velocity in
            base_link [3], angular velocity in base_link [3]), REP-105.
        odom_to_state: the inverse of ``state_to_odom``.
        command_fields: the Twist field carrying each action component, in order
            (e.g. ``("linear.x", "angular.z")``), for ``/cmd_vel``, ``/cmd`` and ``/cmd_applied``.
        angle_indices: state components that are angles (rad; fed to networks as sin/cos,
            differences wrapped).
        quaternion_slice: (start, stop) of a unit quaternion [w, x, y, z] in the state, if any.
        invariant_indices: components the dynamics do not depend on (absolute position on a
            floor or in the air, given the environment latent): networks never read them, so
            a model trained on one part of the arena applies everywhere.
        planar_velocity: (ẋ index, ẏ index, heading index) of a planar robot: the adaptive
            module reads the history in the robot frame (forward / lateral speed, no heading),
            so what it infers from a manoeuvre does not depend on where the robot points.
            With ``heading_vector`` set, the heading index is unused (the heading comes from
            the vector).
        heading_vector: (cos θ index, sin θ index) of a heading carried in the state as a unit
            vector (the Sphero): networks read both as plain components, a predicted state
            renormalises the pair, and the planar history frame takes θ from it.
        position_indices: the state components that are the position in ``odom`` (x[, y[, z]];
            the rest zero), as ``state_to_odom`` gives it: many states' positions at once
            (the planner's rollout markers) without a call per state.
    """

    name: str
    state_labels: tuple[str, ...]
    action_labels: tuple[str, ...]
    action_low: tuple[float, ...]
    action_high: tuple[float, ...]
    safe_action: tuple[float, ...]
    dt: float
    env_factor_labels: tuple[str, ...]
    history_len: int
    command_topic: str
    state_to_odom: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
    odom_to_state: Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]
    command_fields: tuple[str, ...] = ()
    angle_indices: tuple[int, ...] = ()
    quaternion_slice: tuple[int, int] | None = None
    invariant_indices: tuple[int, ...] = ()
    planar_velocity: tuple[int, int, int] | None = None
    heading_vector: tuple[int, int] | None = None
    position_indices: tuple[int, ...] = (0, 1)

    @property
    def nx(self) -> int:
        return len(self.state_labels)

    @property
    def nu(self) -> int:
        return len(self.action_labels)

    @property
    def ne(self) -> int:
        return len(self.env_factor_labels)

    def clip_action(self, action: np.ndarray) -> np.ndarray:
        """Clip an action [..., nu] to the bounds. Raises ValueError on NaN/Inf or wrong size."""
        a = np.asarray(action, dtype=float)
        if a.shape[-1:] != (self.nu,):
            raise ValueError(f"{self.name}: action must have {self.nu} components "
                             f"{self.action_labels}, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{self.name}: action contains NaN or Inf: {a.tolist()}")
        return np.clip(a, self.action_low, self.action_high)
