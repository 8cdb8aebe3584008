"""camera_blob_tracker: /camera/image_raw + /camera/camera_info -> /robot/pose.

Finds the robot's two LED patches in each image (perception/blob_tracker.py) and publishes its
planar pose as geometry_msgs/PoseStamped in ``odom`` (z = 0, yaw only), stamped with the image's
stamp. A frame without a pose publishes nothing; /diagnostics counts frames, poses and every
failure reason (missing patch, wrong encoding, zero-size image, no camera_info, …).
"""

from __future__ import annotations

import sys
from collections import Counter

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image

from adnode_ros.node_support.parameters import declare_settings, reject_unknown_parameters
from adnode_ros.node_support.runtime import (
    LOCKSTEP_QOS,
    diagnostic_array,
    diagnostics_publisher,
    run_node,
)
from adnode_ros.perception.blob_tracker import REASONS, BlobTracker, BlobTrackerSettings
from adnode_ros.perception.camera import CalibrationError, CameraIntrinsics
from adnode_ros.robots.frames import yaw_to_quat_xyzw
from adnode_ros.stamps import TimingWindow

POSE_FRAME = "odom"
#: Counter key of a camera_info message the tracker cannot use.
BAD_CAMERA_INFO = "bad_camera_info"
#: Log a failure reason at most this often, wall s.
LOG_THROTTLE_S = 5.0


class CameraBlobTracker(Node):
    """The colour-blob tracker as a ROS node (see module docstring)."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("camera_blob_tracker", **node_kwargs)
        self.settings = declare_settings(self, BlobTrackerSettings)
        reject_unknown_parameters(self)
        self.tracker = BlobTracker(self.settings)
        self.intrinsics: CameraIntrinsics | None = None
        self.counts: Counter[str] = Counter({"frames": 0, "poses": 0, BAD_CAMERA_INFO: 0,
                                             **{r: 0 for r in REASONS}})
        self.last_reason = ""
        #: Wall time of the latest image callbacks (tracking and publishing), s.
        self.callback_s = TimingWindow("callback")
        #: Wall time of the tracking alone (decode, search, pose; not rclpy's or publishing), s.
        self.track_s = TimingWindow("track")
        self.pub_pose = self.create_publisher(PoseStamped, "/robot/pose", LOCKSTEP_QOS)
        self.pub_diag = diagnostics_publisher(self, self._publish_diagnostics)
        self.create_subscription(CameraInfo, "/camera/camera_info", self._on_info, LOCKSTEP_QOS)
        self.create_subscription(Image, "/camera/image_raw", self._on_image, LOCKSTEP_QOS)

    def _on_info(self, msg: CameraInfo) -> None:
        try:
            self.intrinsics = CameraIntrinsics(
                width=msg.width, height=msg.height, k=tuple(msg.k), d=tuple(msg.d),
                distortion_model=msg.distortion_model, p=tuple(msg.p), r=tuple(msg.r))
        except CalibrationError as exc:
            self.intrinsics = None
            self.counts[BAD_CAMERA_INFO] += 1
            self.get_logger().warn(f"unusable camera_info: {exc}",
                                   throttle_duration_sec=LOG_THROTTLE_S)

    def _on_image(self, msg: Image) -> None:
        with self.callback_s.timed():
            self._track(msg)

    def _track(self, msg: Image) -> None:
        self.counts["frames"] += 1
        with self.track_s.timed():
            result = self.tracker.track_buffer(msg.data, msg.width, msg.height, msg.step,
                                               msg.encoding, self.intrinsics)
        if result.pose is None:
            self.counts[result.reason] += 1
            self.last_reason = f"{result.reason}: {result.detail}"
            self.get_logger().warn(f"no pose: {self.last_reason}",
                                   throttle_duration_sec=LOG_THROTTLE_S)
            return
        self.counts["poses"] += 1
        out = PoseStamped()
        out.header.stamp = msg.header.stamp
        out.header.frame_id = POSE_FRAME
        out.pose.position.x, out.pose.position.y = result.pose.x, result.pose.y
        o = out.pose.orientation
        o.x, o.y, o.z, o.w = (float(v) for v in yaw_to_quat_xyzw(result.pose.theta))
        self.pub_pose.publish(out)

    def _publish_diagnostics(self) -> None:
        failures = self.counts["frames"] - self.counts["poses"]
        level = DiagnosticStatus.WARN if failures else DiagnosticStatus.OK
        message = self.last_reason or "ok"
        values = dict(self.counts, last_reason=self.last_reason)
        values.update(self.callback_s.values(), **self.track_s.values(),
                      windowed_frames=self.tracker.windowed,
                      whole_frames=self.tracker.whole)
        self.pub_diag.publish(diagnostic_array(self, level, message, values, summary=True))


def main(args=None) -> int:
    """Entry point of the ``camera_blob_tracker`` executable."""
    return run_node(CameraBlobTracker, args)


if __name__ == "__main__":
    sys.exit(main())
