"""Frames from an OpenCV VideoCapture (a camera device or a video file) without ROS, and the
settings of the ``camera_driver`` node."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from adnode_ros.settings import setting

#: Frame rate used when neither the settings nor the source give one, frames/s.
FALLBACK_FPS = 30.0


class VideoSourceError(RuntimeError):
    """The device or file cannot be opened; names it."""


@dataclass(frozen=True)
class CameraDriverSettings:
    """Settings of ``camera_driver`` (its ROS parameters)."""

    device: int = setting(-1, "VideoCapture device index (0 = /dev/video0); -1 = read "
                          "video_file instead")
    video_file: str = setting("", "video file to publish frame by frame (when device is -1)")
    fps: float = setting(0.0, "publishing rate, frames/s; 0 = the source's own rate")
    loop: bool = setting(False, "video file: start again at its end (else the node exits)")
    calibration_file: str = setting("", "camera_calibration YAML published as "
                                    "/camera/camera_info; empty = no camera_info")
    frame_id: str = setting("camera_optical_frame", "header.frame_id of image and camera_info")

    def __post_init__(self) -> None:
        if (self.device >= 0) == bool(self.video_file):
            raise ValueError("set exactly one of device (>= 0) and video_file")
        if self.fps < 0:
            raise ValueError(f"fps must be >= 0, got {self.fps}")


class VideoSource:
    """An opened device or video file (``CameraDriverSettings`` say which)."""

    def __init__(self, settings: CameraDriverSettings) -> None:
        self.settings = settings
        self.name = settings.video_file if settings.device < 0 else f"device {settings.device}"
        source = settings.video_file if settings.device < 0 else settings.device
        self.capture = cv2.VideoCapture(source)
        if not self.capture.isOpened():
            raise VideoSourceError(f"cannot open {self.name}")

    @property
    def fps(self) -> float:
        """Frames/s: the ``fps`` setting, else the source's rate, else FALLBACK_FPS."""
        own = self.capture.get(cv2.CAP_PROP_FPS)
        return self.settings.fps or (own if own and own > 0 else FALLBACK_FPS)

    def read(self) -> np.ndarray | None:
        """The next BGR frame [H, W, 3] uint8; None at the end of a file (without ``loop``)
        or when the device delivers nothing."""
        ok, frame = self.capture.read()
        if not ok and self.settings.loop and self.settings.device < 0:
            self.capture.set(cv2.CAP_PROP_POS_FRAMES, 0)
            ok, frame = self.capture.read()
        return frame if ok else None

    def close(self) -> None:
        self.capture.release()
