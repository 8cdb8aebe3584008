"""A scripted turn-then-drive controller for the diff-drive robot on ground truth.

Used by the demo before a learned planner exists and by the feasibility test of the goal task.
It turns on the spot toward the goal, then drives with heading correction and slows down
linearly inside ``slow_radius``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adnode_ros.robots.frames import wrap_angle
from adnode_ros.settings import setting


@dataclass(frozen=True)
class TurnThenDriveSettings:
    """Gains of the scripted controller (state [x, y, θ, ẋ, ẏ, ω] in, [u_forward, u_turn] out)."""

    goal: tuple[float, float] = setting((0.0, 0.0), "goal position, m")
    turn_gain: float = setting(2.0, "u_turn per rad of heading error")
    align_tol: float = setting(0.3, "heading error (rad) below which the robot drives")
    cruise_speed: float = setting(0.6, "forward speed set-point far from the goal, m/s")
    slow_radius: float = setting(0.3, "distance (m) inside which the speed falls linearly")
    min_speed: float = setting(0.03, "forward speed set-point at the goal, m/s")


class TurnThenDrive:
    """Turn toward the goal, then drive to it (see module docstring)."""

    def __init__(self, settings: TurnThenDriveSettings = TurnThenDriveSettings()) -> None:
        self.s = settings

    def __call__(self, state: np.ndarray) -> np.ndarray:
        """Action [u_forward, u_turn] for the diff-drive state [6]."""
        x, y, th = state[0], state[1], state[2]
        dx, dy = self.s.goal[0] - x, self.s.goal[1] - y
        dist = float(np.hypot(dx, dy))
        err = float(wrap_angle(np.arctan2(dy, dx) - th))
        u_turn = float(np.clip(self.s.turn_gain * err, -1.0, 1.0))
        if abs(err) > self.s.align_tol:
            return np.array([0.0, u_turn])
        speed = self.s.min_speed + (self.s.cruise_speed - self.s.min_speed) \
            * min(dist / self.s.slow_radius, 1.0)
        return np.array([speed * np.cos(err), u_turn])
