"""sphero_driver: /cmd_vel -> a Sphero BOLT over Bluetooth (spherov2), the hardware stand-in
for sim_bridge.

Subscribes /cmd_vel (Twist: ``linear.x`` = u_forward in [-1, 1], ``angular.z`` = u_turn in
[-pi/4, pi/4] rad) and /robot/odom (its stamps and headings); maps each command to a roll command
(speed, heading) as docs/architecture.md "Sphero commands" fixes it (hardware/sphero_commands.py)
and
sends it through the link (hardware/sphero_link.py: worker thread, stop on loss, reconnect with
back-off). Publishes /cmd_applied (TwistStamped, the action the robot accepted, stamped with
the latest odometry stamp received before it was sent), /sphero/battery
(sensor_msgs/BatteryState) and /diagnostics (connection state, battery, counts). Shows the two
LED patches the tracker follows. Stops the robot when no command came for
``command_timeout_s`` (node clock) and on shutdown. No toy found at start-up: one error line,
exit code 3.
"""

from __future__ import annotations

import math
import sys
import threading
from collections import Counter
from collections.abc import Callable
from functools import partial
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import BatteryState

from adnode_ros.hardware.sphero_commands import RollCommand, SpheroCommandMapper
from adnode_ros.hardware.sphero_driver_core import OdomStamps, SpheroDriverSettings
from adnode_ros.hardware.sphero_link import (
    BatteryReading,
    LinkState,
    SpheroConnectionError,
    SpheroLink,
    find_bolt,
)
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.node_support.parameters import declare_settings, reject_unknown_parameters
from adnode_ros.node_support.runtime import (
    LOCKSTEP_QOS,
    diagnostic_array,
    diagnostics_publisher,
    run_node,
)
from adnode_ros.settings import SettingsError
from adnode_ros.stamps import StalenessWatchdog

#: Watchdog checks per command timeout.
CHECKS_PER_TIMEOUT = 5
LOG_THROTTLE_S = 5.0
#: Exit code when no toy can be connected at start-up.
EXIT_NO_TOY = 3
BATTERY_HEALTH = {"OK": BatteryState.POWER_SUPPLY_HEALTH_GOOD,
                  "LOW": BatteryState.POWER_SUPPLY_HEALTH_GOOD,
                  "CRITICAL": BatteryState.POWER_SUPPLY_HEALTH_DEAD}


class SpheroDriver(Node):
    """The Sphero BOLT as a ROS node (see module docstring).

    Args:
        toy_factory: returns the toy object to drive; default a Bluetooth scan for the BOLT
            the parameters name (tests pass a fake toy here).
    """

    def __init__(self, toy_factory: Callable[[], Any] | None = None, **node_kwargs) -> None:
        super().__init__("sphero_driver", **node_kwargs)
        self.settings = declare_settings(self, SpheroDriverSettings)
        reject_unknown_parameters(self)
        s = self.settings
        try:
            patches, backoff = s.patches(), s.backoff()
        except ValueError as exc:
            raise SettingsError(f"node {self.get_name()}: {exc}") from exc
        self.mapper = SpheroCommandMapper(s.initial_heading_deg)
        self.watchdog = StalenessWatchdog(s.command_timeout_s)
        self.stamps = OdomStamps()
        self.counts: Counter[str] = Counter()
        self.battery: BatteryReading | None = None
        self.last_note = ""
        self._lock = threading.Lock()
        self._destroyed = False
        qos = LOCKSTEP_QOS
        self.pub_applied = self.create_publisher(TwistStamped, "/cmd_applied", qos)
        self.pub_battery = self.create_publisher(BatteryState, "/sphero/battery", qos)
        self.pub_diag = diagnostics_publisher(self, self._publish_diagnostics, qos)
        self.create_subscription(Twist, "/cmd_vel", self._on_cmd_vel, qos)
        self.create_subscription(Odometry, "/robot/odom", self._on_odom, qos)
        factory = toy_factory or partial(find_bolt, s.toy_name, s.scan_timeout_s)
        self.link = SpheroLink(factory, patches, backoff, s.battery_period_s,
                               on_sent=self._on_sent, on_battery=self._on_battery,
                               on_state=self._on_state, on_event=self._log)
        self.link.connect(s.connect_attempts, self.mapper.stop("start-up"))
        self.create_timer(s.command_timeout_s / CHECKS_PER_TIMEOUT, self._check_timeout)
        self.get_logger().info(f"driving {self.link.toy_name}; command timeout "
                               f"{s.command_timeout_s} s, heading {self.mapper.heading_deg:g} deg")

    # -- inputs -------------------------------------------------------------------------------
    def _on_odom(self, msg: Odometry) -> None:
        o = msg.pose.pose.orientation
        self.stamps.odometry(conv.stamp_ns(msg.header.stamp), (o.x, o.y, o.z, o.w))

    def _on_cmd_vel(self, msg: Twist) -> None:
        self.watchdog.heard(self.get_clock().now().nanoseconds)
        if not self.link.connected:
            self.counts["dropped_disconnected"] += 1
            self.get_logger().warn(f"command dropped: the link is {self.link.state.value}",
                                   throttle_duration_sec=LOG_THROTTLE_S)
            return
        command = self.mapper.command(float(msg.linear.x), float(msg.angular.z),
                                      self.stamps.heading_deg(self.settings.yaw_at_zero_rad))
        self.counts["commands"] += 1
        if command.note:
            self.counts["clipped_or_rejected"] += 1
            self.last_note = command.note
            self.get_logger().warn(f"command: {command.note}",
                                   throttle_duration_sec=LOG_THROTTLE_S)
        self.link.send(command)

    def _check_timeout(self) -> None:
        if self.watchdog.expired(self.get_clock().now().nanoseconds):
            self.counts["timeout_stops"] += 1
            note = f"no /cmd_vel for {self.settings.command_timeout_s} s: stop"
            self.last_note = note
            self.get_logger().warn(note, throttle_duration_sec=LOG_THROTTLE_S)
            self.link.send(self.mapper.stop(note))

    # -- link callbacks (worker thread) -------------------------------------------------------
    def _on_sent(self, command: RollCommand) -> None:
        msg = TwistStamped()
        msg.header.stamp = conv.stamp_msg(self.stamps.stamp(self.get_clock().now().nanoseconds))
        msg.header.frame_id = "base_link"
        msg.twist.linear.x, msg.twist.angular.z = (float(v) for v in command.applied)
        self.pub_applied.publish(msg)

    def _on_battery(self, reading: BatteryReading) -> None:
        with self._lock:
            self.battery = reading
        msg = BatteryState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = "base_link"
        msg.voltage = reading.voltage_v
        for name in ("temperature", "current", "charge", "capacity", "design_capacity",
                     "percentage"):
            setattr(msg, name, math.nan)   # the BOLT does not report them
        msg.power_supply_status = BatteryState.POWER_SUPPLY_STATUS_UNKNOWN
        msg.power_supply_health = BATTERY_HEALTH.get(
            reading.state, BatteryState.POWER_SUPPLY_HEALTH_UNKNOWN)
        msg.power_supply_technology = BatteryState.POWER_SUPPLY_TECHNOLOGY_LIPO
        msg.present = True
        msg.serial_number = self.link.toy_name
        self.pub_battery.publish(msg)

    def _on_state(self, state: LinkState, detail: str) -> None:
        if state != LinkState.CONNECTING:
            self._publish_diagnostics()

    def _log(self, level: str, message: str) -> None:
        # one call site per severity: an rclpy logger call site keeps its first severity
        if level == "info":
            self.get_logger().info(message)
        elif level == "warn":
            self.get_logger().warn(message)
        else:
            self.get_logger().error(message)

    # -- outputs ------------------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        with self._lock:
            battery = self.battery
        state = self.link.state
        level = DiagnosticStatus.OK
        if state != LinkState.CONNECTED or (battery and battery.state == "LOW"):
            level = DiagnosticStatus.WARN
        if state == LinkState.CLOSED or (battery and battery.state == "CRITICAL"):
            level = DiagnosticStatus.ERROR
        values = dict(self.counts, **{f"link_{k}": v for k, v in self.link.counts.items()},
                      connection=state.value, toy=self.link.toy_name,
                      battery_v=f"{battery.voltage_v:.2f}" if battery else "",
                      battery_state=battery.state if battery else "",
                      heading_deg=f"{self.mapper.heading_deg:.2f}",
                      unpaired_applied=self.stamps.unpaired, last_error=self.link.last_error,
                      last_note=self.last_note)
        why = self.link.last_error if state != LinkState.CONNECTED else \
            (f"battery {battery.state}" if battery and battery.state != "OK" else "")
        message = f"{state.value}: {why}" if why else state.value
        self.pub_diag.publish(diagnostic_array(self, level, message, values, summary=True))

    def destroy_node(self) -> None:
        """Stop the robot and disconnect, then destroy the node (once; later calls do
        nothing)."""
        if self._destroyed:
            return
        self._destroyed = True
        self.link.close(self.mapper.stop("shutdown"))
        super().destroy_node()


def main(args=None) -> int:
    """Entry point of the ``sphero_driver`` executable."""
    return run_node(SpheroDriver, args, exit_codes={SpheroConnectionError: EXIT_NO_TOY})


if __name__ == "__main__":
    sys.exit(main())
