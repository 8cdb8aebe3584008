"""Random actions for data collection on the Sphero (and its stand-in) or the simulated
diff-drive, kept on the table (the arena) by a boundary rule; the ``random_driver`` node's logic
without ROS.

The paper collects its Sphero data "by commanding the robot with random actions from a randomly
placed location on the pool table". Each control step the driver answers the state [x, y, cos θ,
sin θ, ẋ, ẏ, ω] with an action [u_forward, u_turn]:

* ``uniform``: u ~ U(action bounds); ``nominal_noise``: u = nominal + N(0, σ), clipped (the
  warm-up rule of docs/architecture.md). A drawn action is held for ``hold_steps`` steps (the
  diff-drive
  data showed that models learnt from actions re-drawn every few steps suit MPPI better than
  one action per trajectory, models/README.md).
* Boundary rule: when the robot, or where it would be ``lookahead_s`` from now at its current
  velocity, is less than ``margin_m`` from a table edge, the random action is replaced by a
  return action: the robot is steered toward the table centre (u_turn = the heading error,
  clipped to the bounds: the Sphero mapping's steering relative to the measured heading, the
  diff-drive's turn input) and drives at
  ``return_speed`` only once its own heading is within ``drive_heading_tol`` of that direction
  (u_forward = 0 before, which also brakes it). The rule lets go once the robot is
  ``margin_m + release_m`` inside the edges and its look-ahead point ``margin_m`` inside.

``robot: diffdrive`` (the ``--driver random`` of ``adnode graph sim_diffdrive``): the state is
[x, y, θ, ẋ, ẏ, ω], the bounds are the diff-drive's (u_forward m/s, u_turn the PID's heading
input), the table is the 2 m × 2 m arena (docs/architecture.md) and ``layout`` is not read. A
stamp gap > 3·dt starts an episode (the hold counter restarts); a repeated stamp is not
answered again (the lock-step rule "each node answers each stamp at most once").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from adnode_ros.control.episodes import EpisodeTracker
from adnode_ros.robots import get_robot
from adnode_ros.robots.frames import wrap_angle
from adnode_ros.robots.sphero import Rectangle, read_layout
from adnode_ros.settings import setting

MODES = ("uniform", "nominal_noise")
ROBOTS = ("sphero", "diffdrive")
#: The diff-drive arena (docs/architecture.md, "Task geometry"): 2 m x 2 m centred on the origin.
DIFFDRIVE_ARENA = Rectangle(-1.0, 1.0, -1.0, 1.0)


def driver_table(robot: str, layout: str) -> Rectangle:
    """The rectangle the driver keeps ``robot`` in: the Sphero layout's table, or the arena."""
    return read_layout(layout).table if robot == "sphero" else DIFFDRIVE_ARENA


@dataclass(frozen=True)
class RandomDriverSettings:
    """Settings of ``random_driver`` (its ROS parameters)."""

    robot: str = setting("sphero", "sphero (the BOLT or its stand-in) | diffdrive (the "
                         "simulated diff-drive in its 2 m x 2 m arena; layout is not read)")
    mode: str = setting("uniform", "uniform: actions ~ U(bounds) | nominal_noise: nominal + "
                        "N(0, noise_sigma), clipped")
    nominal: tuple[float, ...] = setting((0.0, 0.0), "nominal action [u_forward, u_turn rad] "
                                         "of nominal_noise")
    noise_sigma: tuple[float, ...] = setting((0.5, 0.4), "standard deviation of the noise "
                                             "[u_forward, u_turn rad] of nominal_noise")
    hold_steps: int = setting(5, "control steps each drawn action is held")
    seed: int = setting(0, "seed of the action draws")
    layout: str = setting("bare_table", "texture layout YAML whose table rectangle bounds the "
                          "robot (a path or a name in config/sphero_layouts)")
    margin_m: float = setting(0.3, "the boundary rule acts when the robot or its look-ahead "
                              "point comes closer than this to a table edge, m")
    lookahead_s: float = setting(0.5, "look-ahead of the boundary rule at the current "
                                 "velocity, s")
    release_m: float = setting(0.1, "the rule lets go once the robot is margin_m + this "
                               "inside the edges, m")
    return_speed: float = setting(0.3, "u_forward while the rule drives back toward the "
                                  "centre (fraction of full speed)")
    drive_heading_tol: float = setting(0.5, "the rule drives only when the robot's heading is "
                                       "this close to the centre direction, rad")

    def __post_init__(self) -> None:
        if self.robot not in ROBOTS:
            raise ValueError(f"robot must be one of {', '.join(ROBOTS)}, got {self.robot!r}")
        spec = get_robot(self.robot)
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        for name in ("nominal", "noise_sigma"):
            if len(getattr(self, name)) != spec.nu:
                raise ValueError(f"{name} needs {spec.nu} values {spec.action_labels}, got "
                                 f"{list(getattr(self, name))}")
        if any(s < 0 for s in self.noise_sigma):
            raise ValueError(f"noise_sigma must be >= 0, got {list(self.noise_sigma)}")
        if self.hold_steps < 1:
            raise ValueError(f"hold_steps must be >= 1, got {self.hold_steps}")
        if self.margin_m < 0 or self.lookahead_s < 0 or self.release_m < 0:
            raise ValueError("margin_m, lookahead_s and release_m must be >= 0")
        if not 0.0 < self.return_speed <= spec.action_high[0]:
            raise ValueError(f"return_speed must lie in (0, {spec.action_high[0]:g}], got "
                             f"{self.return_speed}")
        if not 0.0 < self.drive_heading_tol <= math.pi:
            raise ValueError(f"drive_heading_tol must lie in (0, π], got "
                             f"{self.drive_heading_tol}")
        table = driver_table(self.robot, self.layout)
        half = min(table.size) / 2
        if self.margin_m + self.release_m >= half:
            raise ValueError(f"margin_m + release_m = {self.margin_m + self.release_m} m leaves "
                             f"no room on a table {table.size[0]:g} m x {table.size[1]:g} m")


def shrink(rect: Rectangle, by: float) -> Rectangle:
    """``rect`` with every edge moved ``by`` m inward."""
    return Rectangle(rect.x_min + by, rect.x_max - by, rect.y_min + by, rect.y_max - by)


@dataclass(frozen=True)
class DriverStep:
    """One answer: the action [2] and whether the boundary rule chose it."""

    action: np.ndarray
    returning: bool


class RandomDriver:
    """Answers states with random actions inside the table (module docstring)."""

    def __init__(self, settings: RandomDriverSettings | None = None) -> None:
        self.settings = s = settings or RandomDriverSettings()
        self.spec = get_robot(s.robot)
        self.table = driver_table(s.robot, s.layout)
        self.inner = shrink(self.table, s.margin_m)
        self.release = shrink(self.table, s.margin_m + s.release_m)
        self.centre = np.array(self.table.centre)
        self.rng = np.random.default_rng(s.seed)
        self.episodes = EpisodeTracker(self.spec.dt)
        self.low, self.high = np.array(self.spec.action_low), np.array(self.spec.action_high)
        self.returning = False
        self.return_steps = 0
        self._held = np.zeros(self.spec.nu)
        self._hold_left = 0
        self._last_stamp: int | None = None

    def draw(self) -> np.ndarray:
        """A fresh random action [2] (``mode``), within the bounds."""
        s = self.settings
        if s.mode == "uniform":
            return self.rng.uniform(self.low, self.high)
        noise = self.rng.normal(0.0, 1.0, self.spec.nu) * np.array(s.noise_sigma)
        return np.clip(np.array(s.nominal) + noise, self.low, self.high)

    def heading(self, state: np.ndarray) -> float:
        """The robot's heading (rad) in its state."""
        if self.settings.robot == "diffdrive":
            return float(state[2])
        return math.atan2(state[3], state[2])

    def velocity(self, state: np.ndarray) -> np.ndarray:
        """The robot's world-frame velocity [2] (m/s) in its state."""
        return state[3:5] if self.settings.robot == "diffdrive" else state[4:6]

    def rule_active(self, state: np.ndarray) -> bool:
        """Whether the boundary rule drives this step (and updates its latch)."""
        p, v = state[:2], self.velocity(state)
        ahead = p + self.settings.lookahead_s * v
        if self.returning:
            self.returning = not (self.release.contains(p) and self.inner.contains(ahead))
        else:
            self.returning = not (self.inner.contains(p) and self.inner.contains(ahead))
        return self.returning

    def return_action(self, state: np.ndarray) -> np.ndarray:
        """Steer toward the table centre; drive once facing it."""
        s = self.settings
        d = self.centre - state[:2]
        toward = math.atan2(d[1], d[0])
        error = float(wrap_angle(toward - self.heading(state)))
        u_turn = float(np.clip(error, self.low[1], self.high[1]))
        facing = abs(error) < s.drive_heading_tol
        return np.array([s.return_speed if facing else 0.0, u_turn])

    def act(self, stamp_ns: int, state: np.ndarray) -> DriverStep | None:
        """The action answering the state [nx] stamped ``stamp_ns`` (ns), or None for a stamp
        already answered or older than the latest."""
        if self._last_stamp is not None and stamp_ns <= self._last_stamp:
            return None
        self._last_stamp = int(stamp_ns)
        state = np.asarray(state, dtype=float)
        if self.episodes.observe(int(stamp_ns)):
            self._hold_left = 0
            self.returning = False
        if self.rule_active(state):
            action = self.return_action(state)
            self._hold_left = 0  # a fresh random action once the rule lets go
            self.return_steps += 1
        else:
            if self._hold_left == 0:
                self._held = self.draw()
                self._hold_left = self.settings.hold_steps
            self._hold_left -= 1
            action = self._held.copy()
        return DriverStep(action, self.returning)
