"""sim_bridge: runs a simulator (diff-drive, quadrotor, mass-spring-damper, the Sphero stand-in)
for the ROS graph.

Publishes /clock, /sim/ground_truth (Odometry), /sim/env_factors (JointState, privileged; not
for the Sphero, whose label comes from texture_labeler), /cmd_applied (TwistStamped), the
camera of the diff-drive and the Sphero stand-in (/camera/image_raw, /camera/camera_info),
/robot/odom for platforms without a camera, and /diagnostics; subscribes /cmd_vel (Twist) or
/cmd (TwistStamped). Lock-step or realtime as docs/architecture.md describes; logic in
sim/session.py.

With ``wait_for_recorder`` (``adnode graph --record`` sets it) and ``wait_for_subscribers`` (the
latent node, a goal_monitor) the first state waits until the recorder and those nodes are
matched, so they see every step (node_support/start_gate.py). Ctrl-C and SIGTERM let the running
callback finish (node_support/orderly_stop.py); at shutdown the bridge prints what it published.
"""

from __future__ import annotations

import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState

from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.node_support.orderly_stop import spin_until_signal, wait_for_acks
from adnode_ros.node_support.parameters import declare_settings, reject_unknown_parameters
from adnode_ros.node_support.runtime import (
    LOCKSTEP_QOS,
    diagnostic_array,
    diagnostics_publisher,
    run_node,
    wall_now_ns,
    wall_now_s,
    wall_timer,
)
from adnode_ros.node_support.start_gate import StartGate
from adnode_ros.sim.session import AppliedCommand, SimBridgeSettings, SimSession, StepOutput

#: How often a bridge waiting to start checks the matches, and names what it waits for.
GATE_CHECK_PERIOD_S = 0.05
GATE_WARN_PERIOD_S = 5.0


class SimBridge(Node):
    """The simulator as a ROS node (see module docstring)."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("sim_bridge", **node_kwargs)
        self.settings = declare_settings(self, SimBridgeSettings)
        reject_unknown_parameters(self)
        self.session = SimSession(self.settings)
        self.spec = self.session.spec
        qos = LOCKSTEP_QOS
        self.pub_clock = self.create_publisher(Clock, "/clock", qos)
        self.pub_truth = self.create_publisher(Odometry, "/sim/ground_truth", qos)
        self.pub_env = self.create_publisher(JointState, "/sim/env_factors", qos) \
            if self.settings.publishes_env_factors else None
        self.pub_applied = self.create_publisher(TwistStamped, "/cmd_applied", qos)
        self.pub_diag = diagnostics_publisher(self, self._publish_diagnostics, qos)
        self.pub_odom = self.pub_image = self.pub_info = self.camera_info = None
        if self.settings.has_camera:
            self.pub_image = self.create_publisher(Image, "/camera/image_raw", qos)
            self.pub_info = self.create_publisher(CameraInfo, "/camera/camera_info", qos)
            self.camera_info = self.session.sim.camera_info()
        else:
            self.pub_odom = self.create_publisher(Odometry, "/robot/odom", qos)
        if self.spec.command_topic == "/cmd_vel":
            self.create_subscription(Twist, "/cmd_vel", self._on_twist, qos)
        else:
            self.create_subscription(TwistStamped, "/cmd", self._on_twist_stamped, qos)
        self._last_publish_s = wall_now_s()
        self.sent = {pub.topic_name: 0 for pub in self._state_publishers()}
        self.started = False
        first = self.session.start()
        self.get_logger().info(
            f"{self.settings.robot} in {self.settings.mode} mode, command on "
            f"{self.spec.command_topic}, dt {self.spec.dt} s")
        s = self.settings
        self.gate = StartGate(self, self._state_publishers, s.wait_for_recorder,
                              s.wait_for_subscribers)
        if self.gate.needed:
            self._waiting_since_s = self._warned_s = wall_now_s()
            self._gate_timer = wall_timer(self, GATE_CHECK_PERIOD_S,
                                          lambda: self._start_when_ready(first))
            self.get_logger().info(f"waiting for {', '.join(self.gate.names())}")
        else:
            self._start(first)

    # -- start ------------------------------------------------------------------------------
    def _state_publishers(self) -> list:
        return [p for p in (self.pub_clock, self.pub_truth, self.pub_env, self.pub_applied,
                            self.pub_image, self.pub_info, self.pub_odom) if p is not None]

    def _start(self, first: StepOutput) -> None:
        """Publish the first state and start stepping."""
        self.started = True
        self._publish_state(first)
        if self.settings.mode == "lockstep":
            wall_timer(self, self.settings.lockstep_wait_s, self._republish_if_waiting)
        else:
            wall_timer(self, self.spec.dt, self._realtime_tick)

    def _start_when_ready(self, first: StepOutput) -> None:
        if self.gate.open():
            self._gate_timer.cancel()
            self.get_logger().info(f"{' and '.join(self.gate.names())} ready after "
                                   f"{wall_now_s() - self._waiting_since_s:.1f} s; starting")
            self._start(first)
        elif wall_now_s() - self._warned_s >= GATE_WARN_PERIOD_S:
            self._warned_s = wall_now_s()
            self.get_logger().warn(f"still waiting for {self.gate.waiting_for()}")

    # -- commands ---------------------------------------------------------------------------
    def _on_twist(self, msg: Twist) -> None:
        self._on_command(conv.action_from_twist(self.spec, msg))

    def _on_twist_stamped(self, msg: TwistStamped) -> None:
        current = self.session.current
        if current is not None and conv.stamp_ns(msg.header.stamp) < current.stamp_ns:
            self.session.counts["stale_dropped"] += 1
            return
        self._on_command(conv.action_from_twist(self.spec, msg.twist))

    def _on_command(self, action: np.ndarray) -> None:
        if not self.started:   # no state is out yet: nothing to answer
            return
        if self.settings.mode == "lockstep":
            self._advance(action)
        else:
            self.session.hold(action, wall_now_ns())

    def _realtime_tick(self) -> None:
        self._advance(self.session.realtime_command(wall_now_ns()))

    def _advance(self, action: np.ndarray) -> None:
        applied, out = self.session.advance(action)
        if applied is not None:
            self._publish_applied(applied)
        if out is not None:
            self._publish_state(out)
        elif self.session.finished and applied is None:
            self.get_logger().info("all episodes done; idling", once=True)

    # -- publishing -------------------------------------------------------------------------
    def _publish_applied(self, applied: AppliedCommand) -> None:
        if applied.note:
            self.get_logger().warn(f"command at stamp {applied.stamp_ns} ns: {applied.note}")
        self._send(self.pub_applied, conv.twist_stamped(self.spec, applied.action,
                                                        applied.stamp_ns))

    def _send(self, pub, msg) -> None:
        pub.publish(msg)
        self.sent[pub.topic_name] += 1

    def _publish_state(self, out: StepOutput, frames: bool = True) -> None:
        self._send(self.pub_clock, Clock(clock=conv.stamp_msg(out.stamp_ns)))
        if self.pub_env is not None:
            self._send(self.pub_env, conv.joint_state(self.spec.env_factor_labels,
                                                      out.env_factors, out.stamp_ns))
        if frames and self.pub_image is not None:
            for frame in out.frames:
                self._send(self.pub_info, conv.camera_info(self.camera_info, frame.stamp_ns))
                self._send(self.pub_image, conv.image_bgr8(frame.image, frame.stamp_ns))
        self._send(self.pub_truth, conv.odometry(self.spec, out.state, out.stamp_ns))
        if self.pub_odom is not None:
            self._send(self.pub_odom, conv.odometry(self.spec, out.state, out.stamp_ns))
        self._last_publish_s = wall_now_s()

    def _republish_if_waiting(self) -> None:
        if self.session.current is None or \
                wall_now_s() - self._last_publish_s < 0.9 * self.settings.lockstep_wait_s:
            return
        self.session.counts["republished"] += 1
        self._publish_state(self.session.current)

    def _publish_diagnostics(self) -> None:
        level = DiagnosticStatus.WARN if self.session.counts["rejected"] else DiagnosticStatus.OK
        self.pub_diag.publish(diagnostic_array(self, level, self.session.last_note or "ok",
                                               {**self.session.diagnostics(),
                                                "started": self.started}, summary=True))

    def destroy_node(self) -> None:
        """Let the subscribers acknowledge what was published, then print it per topic
        (printed: after Ctrl-C /rosout may be gone)."""
        if not wait_for_acks(self._state_publishers()):
            print("sim_bridge: not every subscriber acknowledged the last messages",
                  file=sys.stderr, flush=True)
        print("sim_bridge: sent " + ", ".join(f"{t} {n}" for t, n in self.sent.items()),
              file=sys.stderr, flush=True)
        super().destroy_node()


def main(args=None) -> int:
    """Entry point of the ``sim_bridge`` executable."""
    return run_node(SimBridge, args, run=spin_until_signal)


if __name__ == "__main__":
    sys.exit(main())
