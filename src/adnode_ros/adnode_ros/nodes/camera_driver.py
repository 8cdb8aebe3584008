"""camera_driver: /camera/image_raw (bgr8) from an OpenCV VideoCapture device or a video file,
and /camera/camera_info from a camera_calibration YAML, both stamped with the node clock. A
relative ``calibration_file`` not found in the working directory is looked up in the package's
share/adnode_ros/config (``overhead_camera.yaml`` is the simulated camera's calibration).

Frames are read on a wall-clock timer at ``fps`` (or the source's own rate), so a recorded video
can stand in for the overhead camera. At the end of a video file (without ``loop``) the node
shuts down and exits 0.
"""

from __future__ import annotations

import sys
from pathlib import Path

import rclpy
from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image

from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.node_support.parameters import declare_settings, reject_unknown_parameters
from adnode_ros.node_support.runtime import LOCKSTEP_QOS, run_node, wall_timer
from adnode_ros.perception.camera import CalibrationError, CameraIntrinsics, read_calibration_yaml
from adnode_ros.perception.video_source import CameraDriverSettings, VideoSource, VideoSourceError
from adnode_ros.settings import SettingsError

PACKAGE = "adnode_ros"


#: The source tree's config/ (editable installs, where no ament index may be set up).
SOURCE_CONFIG = Path(__file__).resolve().parents[2] / "config"


def resolve_config_file(name: str) -> Path:
    """``name`` as given when it exists, else the file of that name in the package's
    share/adnode_ros/config (where colcon installs config/*.yaml), else in the source tree's
    config/."""
    path = Path(name)
    if path.exists() or path.is_absolute():
        return path
    try:
        shared = Path(get_package_share_directory(PACKAGE)) / "config" / name
    except (PackageNotFoundError, ValueError, OSError):  # OSError: AMENT_PREFIX_PATH unset
        shared = None
    if shared is not None and shared.exists():
        return shared
    source = SOURCE_CONFIG / name
    return source if source.exists() else path


def camera_info_msg(cal: CameraIntrinsics, frame_id: str) -> CameraInfo:
    """sensor_msgs/CameraInfo of a calibration (stamp left to the caller)."""
    msg = CameraInfo()
    msg.header.frame_id = frame_id
    msg.width, msg.height = cal.width, cal.height
    msg.distortion_model = cal.distortion_model
    msg.d = [float(v) for v in cal.d]
    msg.k = [float(v) for v in cal.k]
    msg.r = [float(v) for v in cal.r]
    msg.p = [float(v) for v in cal.projection]
    return msg


class CameraDriver(Node):
    """Publishes a camera or video file (see module docstring)."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("camera_driver", **node_kwargs)
        self.settings = declare_settings(self, CameraDriverSettings)
        reject_unknown_parameters(self)
        s = self.settings
        try:
            self.info = None
            if s.calibration_file:
                cal = read_calibration_yaml(resolve_config_file(s.calibration_file))
                self.info = camera_info_msg(cal, s.frame_id)
            self.source = VideoSource(s)
        except (CalibrationError, VideoSourceError) as exc:
            raise SettingsError(f"node {self.get_name()}: {exc}") from exc
        self.frames = 0
        self.pub_image = self.create_publisher(Image, "/camera/image_raw", LOCKSTEP_QOS)
        self.pub_info = self.create_publisher(CameraInfo, "/camera/camera_info", LOCKSTEP_QOS) \
            if self.info is not None else None
        fps = self.source.fps
        wall_timer(self, 1.0 / fps, self._tick)
        self.get_logger().info(f"publishing {self.source.name} at {fps:g} frames/s")

    def _tick(self) -> None:
        frame = self.source.read()
        if frame is None:
            self.get_logger().info(f"{self.source.name}: no more frames after {self.frames}; "
                                   "shutting down")
            rclpy.try_shutdown()
            return
        stamp = self.get_clock().now().nanoseconds
        if self.info is not None:
            if (self.info.width, self.info.height) != (frame.shape[1], frame.shape[0]):
                self.get_logger().warn(
                    f"frames are {frame.shape[1]}x{frame.shape[0]} but the calibration is "
                    f"{self.info.width}x{self.info.height}", once=True)
            self.info.header.stamp = conv.stamp_msg(stamp)
            self.pub_info.publish(self.info)
        self.pub_image.publish(conv.image_bgr8(frame, stamp, self.settings.frame_id))
        self.frames += 1

    def destroy_node(self) -> None:
        """Release the capture, then the node."""
        self.source.close()
        super().destroy_node()


def main(args=None) -> int:
    """Entry point of the ``camera_driver`` executable."""
    return run_node(CameraDriver, args)


if __name__ == "__main__":
    sys.exit(main())
