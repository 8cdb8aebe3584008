"""latent_inference: /robot/odom + /cmd_applied (+ /sim/env_factors) -> /robot/latent.

One sensor_msgs/JointState per odometry stamp, stamped with it (``name`` z0 … z{nz−1},
``history_complete``; docs/architecture.md): z̃ from the adaptive module over the last M (state,
applied
action) pairs, the encoder of /sim/env_factors (Phase 1 kinds) or e₀ held (fixed NODE). The
pairing, episodes, re-publishes and rejections (NaN/Inf, not a unit quaternion: counted by
reason) are control/latent_core.py's. Online learning form (b) (``online_learning.enabled``)
estimates the factors ê from the transitions in a background thread
(training/online/worker.py), publishes z̃ = g(ê) and saves the adapted estimate with the
checkpoint on shutdown (the next run starts from it)."""

from __future__ import annotations

import sys
import time

import numpy as np
import torch
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import JointState

from adnode_ros.control.latent_core import (
    EVENT_NO_ENV,
    EVENT_NON_FINITE,
    EVENT_OUT_OF_ORDER,
    Latent,
    LatentCore,
    LatentNodeSettings,
    OnlineSample,
)
from adnode_ros.data.messages import joint_fields_to_env, latent_labels
from adnode_ros.dynamics import CheckpointError, MissingEncoderError, load_model, read_config
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.node_support.model_location import ModelLocation, node_checkpoint
from adnode_ros.node_support.parameters import declare_settings, reject_unknown_parameters
from adnode_ros.node_support.runtime import (
    LOCKSTEP_QOS,
    diagnostic_array,
    diagnostics_publisher,
    run_node,
    wall_now_s,
    wall_timer,
)
from adnode_ros.settings import SettingsError
from adnode_ros.stamps import TimingWindow
from adnode_ros.training.online.worker import OnlineLearningSettings, OnlineWorker

#: Counter key of a message whose stamp is not a time (negative, nanosec >= 1e9): dropped.
INVALID_STAMP = "invalid_stamp"
#: How often pending latents are checked against ``pair_wait_s``, wall s.
POLL_PERIOD_S = 0.02
ONLINE_PREFIX = "online_learning."
LOG_THROTTLE_S = 5.0


class LatentInference(Node):
    """The latent-inference node (see module docstring)."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("latent_inference", **node_kwargs)
        self.settings = declare_settings(self, LatentNodeSettings)
        self.online_settings = declare_settings(self, OnlineLearningSettings,
                                                prefix=ONLINE_PREFIX)
        location = declare_settings(self, ModelLocation)
        reject_unknown_parameters(self)
        s = self.settings
        torch.set_num_threads(s.threads)
        self.model_dir = node_checkpoint(self, s.model_path, location)
        try:
            self.model = load_model(self.model_dir, robot=s.robot, device=s.device)
        except CheckpointError as exc:
            raise SettingsError(f"node {self.get_name()}: {exc}") from exc
        self.worker: OnlineWorker | None = None
        if self.online_settings.enabled:
            adapted = read_config(self.model_dir).get("training", {}) \
                .get("online_learning", {}).get("estimator")
            try:
                self.worker = OnlineWorker(self.model, self.online_settings, adapted)
            except (MissingEncoderError, ValueError) as exc:
                raise SettingsError(f"node {self.get_name()}: online learning: {exc}") from exc
        self.core = LatentCore(self.model, s.pair_wait_s, s.stored_latents,
                               on_sample=self._on_sample if self.worker else None)
        if self.worker is not None:
            self.core.use_latent(self.worker.take_latent())   # g(prior) from the first step
        self.spec = self.model.spec
        self.labels = latent_labels(self.model.nz)
        #: Wall time of the latest odometry callbacks (latent computed and published), s.
        self.callback_s = TimingWindow("odom_callback")
        self.swaps = 0
        # subscriptions before publishers: whoever waits for our publisher (the recorder's
        # ready, the bridge) then finds our subscriptions announced too, so no step-0 pair
        self.create_subscription(Odometry, "/robot/odom", self._on_odom, LOCKSTEP_QOS)
        self.create_subscription(TwistStamped, "/cmd_applied", self._on_applied, LOCKSTEP_QOS)
        if self.model.uses_env:
            self.create_subscription(JointState, "/sim/env_factors", self._on_env, LOCKSTEP_QOS)
        self.pub_latent = self.create_publisher(JointState, "/robot/latent", LOCKSTEP_QOS)
        self.pub_diag = diagnostics_publisher(self, self._publish_diagnostics)
        wall_timer(self, POLL_PERIOD_S, lambda: self._publish(self.core.poll(wall_now_s())))
        self.get_logger().info(
            f"{self.model.kind} ({self.model.latent_source} latent, M = {self.model.history_len},"
            f" nz = {self.model.nz}) from {self.model_dir}; online learning "
            f"{'on' if self.worker else 'off'}")

    # -- inputs -----------------------------------------------------------------------------
    def _valid(self, msg) -> bool:
        """False (and counted) for a message whose stamp is not a time."""
        if conv.valid_stamp(msg.header.stamp):
            return True
        self.core.counts[INVALID_STAMP] = self.core.counts.get(INVALID_STAMP, 0) + 1
        return False

    def _on_odom(self, msg: Odometry) -> None:
        if not self._valid(msg):
            return
        with self.callback_s.timed():
            self._add_odometry(msg)

    def _add_odometry(self, msg: Odometry) -> None:
        try:
            state = conv.checked_state_from_odometry(self.spec, msg)
        except ValueError as exc:   # the core counts it non-finite; the reason is counted here
            reason = conv.rejection_reason(exc)
            self.core.counts[reason] = self.core.counts.get(reason, 0) + 1
            self.get_logger().warn(f"odometry rejected: {exc}",
                                   throttle_duration_sec=LOG_THROTTLE_S)
            state = np.full(self.spec.nx, np.nan)   # the step stays one, without a state
        self._publish(self.core.add_odometry(conv.stamp_ns(msg.header.stamp), state,
                                             wall_now_s()))

    def _on_applied(self, msg: TwistStamped) -> None:
        if not self._valid(msg):
            return
        action = conv.action_from_twist(self.spec, msg.twist)
        self._publish(self.core.add_applied(conv.stamp_ns(msg.header.stamp), action,
                                            wall_now_s()))

    def _on_env(self, msg: JointState) -> None:
        if not self._valid(msg):
            return
        try:
            env = joint_fields_to_env(self.spec, msg.name, msg.position)
        except ValueError as exc:
            self.core.counts[EVENT_NON_FINITE] += 1
            self.get_logger().warn(f"env factors rejected: {exc}",
                                   throttle_duration_sec=LOG_THROTTLE_S)
            return
        self._publish(self.core.add_env(conv.stamp_ns(msg.header.stamp), env, wall_now_s()))

    def _on_sample(self, sample: OnlineSample) -> None:
        self.worker.submit(sample.state, sample.action, sample.next_state)

    # -- outputs ----------------------------------------------------------------------------
    def _publish(self, latents: list[Latent]) -> None:
        if self.worker is not None:
            latent = self.worker.take_latent()
            if latent is not None:
                self.core.use_latent(latent)
                self.swaps += 1
        for latent in latents:
            values = np.append(latent.z, 1.0 if latent.history_complete else 0.0)
            self.pub_latent.publish(conv.joint_state(self.labels, values, latent.stamp_ns))

    def _publish_diagnostics(self) -> None:
        counts = self.core.counts
        bad = counts[EVENT_OUT_OF_ORDER] + counts[EVENT_NON_FINITE] + counts[EVENT_NO_ENV] + \
            counts.get(INVALID_STAMP, 0)
        values = dict(counts, kind=self.model.kind, episodes=self.core.episodes.episodes)
        values.update(self.callback_s.values())
        if self.worker is not None:
            values.update(self.worker.diagnostics(), online_latent_swaps=self.swaps)
        level = DiagnosticStatus.WARN if bad else DiagnosticStatus.OK
        self.pub_diag.publish(diagnostic_array(self, level, "ok" if not bad else
                                               f"{bad} inputs rejected or unanswerable", values,
                                               summary=True))

    def destroy_node(self) -> None:
        """Stop online learning and save the adapted model, then the node."""
        if self.worker is not None:
            start = time.monotonic()
            original = read_config(self.model_dir).get("training", {})
            path = self.worker.stop(self.online_settings.output_for(self.settings.model_path),
                                    training={"offline": original})
            # printed, not logged: after Ctrl-C the context that /rosout needs is already gone
            print(f"latent_inference: saved the adapted model to {path} ({self.worker.updates} "
                  f"updates, {self.worker.samples} samples, estimate "
                  f"{self.worker.estimate.round(4).tolist()}, {time.monotonic() - start:.1f} s)",
                  file=sys.stderr)
            self.worker = None
        super().destroy_node()


def main(args=None) -> int:
    """Entry point of the ``latent_inference`` executable."""
    return run_node(LatentInference, args)


if __name__ == "__main__":
    sys.exit(main())
