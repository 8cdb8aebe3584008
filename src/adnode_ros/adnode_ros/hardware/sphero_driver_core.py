"""The ``sphero_driver`` node's logic without ROS: its settings and the stamp rule of
``/cmd_applied``.

* u_turn steers relative to the heading of the latest ``/robot/odom`` (hardware/
  sphero_commands.py), converted to the BOLT's heading frame with ``yaw_at_zero_rad``.
* Commands older than ``command_timeout_s`` on the node clock (sim time with
  ``use_sim_time``) stop the robot once (stamps.StalenessWatchdog, shared with the bridge's
  realtime mode); the next command drives again.
* ``/cmd_applied`` is stamped with the latest ``/robot/odom`` stamp received before the command
  was sent (docs/architecture.md): :class:`OdomStamps`; before any odometry it falls back to the
  node clock
  and counts the message as unpaired.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from adnode_ros.hardware.sphero_link import BackOff, LedPatch
from adnode_ros.robots.frames import quat_xyzw_to_yaw
from adnode_ros.robots.sphero import yaw_to_heading_deg
from adnode_ros.settings import setting


@dataclass(frozen=True)
class SpheroDriverSettings:
    """Settings of ``sphero_driver`` (its ROS parameters)."""

    toy_name: str = setting("", "Bluetooth name of the BOLT (e.g. SB-1A2B); empty = the first "
                            "BOLT the scan finds")
    scan_timeout_s: float = setting(10.0, "Bluetooth scan time per connection attempt, s")
    connect_attempts: int = setting(3, "connection attempts at start-up before the node exits "
                                    "with an error")
    reconnect_initial_s: float = setting(0.5, "first delay before reconnecting after a lost "
                                         "connection, s (doubles per failed attempt)")
    reconnect_max_s: float = setting(8.0, "longest delay between reconnection attempts, s")
    command_timeout_s: float = setting(0.5, "stop the robot (speed 0) when no /cmd_vel came "
                                       "for this long, s of the node clock")
    initial_heading_deg: float = setting(0.0, "heading commands are relative to before the "
                                         "first /robot/odom arrives, degrees clockwise in the "
                                         "BOLT's frame (0 = its aim direction)")
    yaw_at_zero_rad: float = setting(0.0, "odom yaw (rad) the BOLT faces at its heading 0 (its "
                                     "aim direction): u_turn steers relative to the heading "
                                     "measured in /robot/odom, converted with it")
    front_patch_rgb: tuple[int, ...] = setting((255, 0, 0), "front LED patch colour [r, g, b], "
                                               "0..255 (the tracker's front_hsv_* range)")
    rear_patch_rgb: tuple[int, ...] = setting((0, 0, 255), "rear LED patch colour [r, g, b], "
                                              "0..255 (the tracker's rear_hsv_* range)")
    front_patch_rect: tuple[int, ...] = setting(
        (2, 0, 5, 1), "front patch on the 8x8 LED matrix [x1, y1, x2, y2], pixels 0..7 "
        "inclusive; put it on the edge facing heading 0")
    rear_patch_rect: tuple[int, ...] = setting((2, 6, 5, 7), "rear patch on the LED matrix "
                                               "[x1, y1, x2, y2], pixels 0..7 inclusive")
    battery_period_s: float = setting(5.0, "battery read-out period, wall s (also the link "
                                      "heartbeat while no commands come)")

    def __post_init__(self) -> None:
        if not self.scan_timeout_s > 0 or not self.command_timeout_s > 0:
            raise ValueError("scan_timeout_s and command_timeout_s must be > 0")
        if self.connect_attempts < 1:
            raise ValueError(f"connect_attempts must be >= 1, got {self.connect_attempts}")
        for name in ("front_patch_rgb", "rear_patch_rgb"):
            if len(getattr(self, name)) != 3:
                raise ValueError(f"{name} must be [r, g, b], got {list(getattr(self, name))}")
        for name in ("front_patch_rect", "rear_patch_rect"):
            if len(getattr(self, name)) != 4:
                raise ValueError(f"{name} must be [x1, y1, x2, y2], "
                                 f"got {list(getattr(self, name))}")
        self.patches()
        self.backoff()

    def patches(self) -> tuple[LedPatch, LedPatch]:
        """The front and rear LED patches (ValueError for a bad rectangle or colour)."""
        return (LedPatch(tuple(self.front_patch_rect), tuple(self.front_patch_rgb)),
                LedPatch(tuple(self.rear_patch_rect), tuple(self.rear_patch_rgb)))

    def backoff(self) -> BackOff:
        """A fresh reconnect back-off (ValueError for bad delays)."""
        return BackOff(self.reconnect_initial_s, self.reconnect_max_s)


class OdomStamps:
    """The latest odometry stamp and heading, for stamping ``/cmd_applied`` and steering
    relative to the measured heading (thread-safe by assignment)."""

    def __init__(self) -> None:
        self.latest_ns: int | None = None
        #: The odom yaw (rad) of the latest odometry, None before any.
        self.latest_yaw: float | None = None
        self.unpaired = 0

    def odometry(self, stamp_ns: int, quat_xyzw: Sequence[float] | None = None) -> None:
        """An odometry message stamped ``stamp_ns`` with orientation ``quat_xyzw`` arrived
        (older stamps are ignored; a non-finite or zero quaternion leaves the heading as it
        was)."""
        if self.latest_ns is None or stamp_ns > self.latest_ns:
            self.latest_ns = stamp_ns
            q = None if quat_xyzw is None else np.asarray(quat_xyzw, dtype=float)
            if q is not None and np.all(np.isfinite(q)) and np.linalg.norm(q) > 0.5:
                self.latest_yaw = float(quat_xyzw_to_yaw(q))

    def heading_deg(self, yaw_at_zero_rad: float) -> float | None:
        """The measured heading in the BOLT's frame (degrees clockwise) of the latest
        odometry, None before any."""
        if self.latest_yaw is None:
            return None
        return yaw_to_heading_deg(self.latest_yaw, yaw_at_zero_rad)

    def stamp(self, fallback_ns: int) -> int:
        """The stamp of an applied command sent now: the latest odometry stamp, else
        ``fallback_ns`` (counted as unpaired)."""
        latest = self.latest_ns
        if latest is None:
            self.unpaired += 1
            return fallback_ns
        return latest
