"""What the live view draws on a camera frame: the tracker's two patches where it finds them
and the estimated pose (the state estimator's odometry) as an arrow on the patch plane,
projected through the camera's calibration (OpenCV)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from adnode_ros.perception.blob_tracker import BlobTrackerSettings, PatchPose
from adnode_ros.perception.camera import FISHEYE_MODELS, CameraIntrinsics

#: Length of the heading arrow on the floor, m.
ARROW_M = 0.12
#: BGR colours of the drawn front patch, rear patch and estimated heading.
FRONT_BGR, REAR_BGR, HEADING_BGR = (0, 0, 255), (255, 0, 0), (0, 220, 255)
#: The white ring around each patch's circle (visible on a patch of its own colour).
RING_BGR = (255, 255, 255)


@dataclass(frozen=True)
class Overlay:
    """The tracker's camera model (its pose and patch height) and the frame's intrinsics."""

    tracker: BlobTrackerSettings
    intrinsics: CameraIntrinsics

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixels [N, 2] of world points [N, 3] (m, odom) through the camera (its distortion
        included)."""
        pose = self.tracker.camera_pose
        rot = pose.rotation.T                       # camera-from-world
        rvec, _ = cv2.Rodrigues(rot)
        tvec = -rot @ pose.position
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 1, 3)
        k, d = self.intrinsics.matrix, np.asarray(self.intrinsics.d, dtype=np.float64)
        if self.intrinsics.distortion_model in FISHEYE_MODELS:
            uv, _ = cv2.fisheye.projectPoints(pts, rvec, tvec, k, d)
        else:
            uv, _ = cv2.projectPoints(pts, rvec, tvec, k, d)
        return uv.reshape(-1, 2)

    def draw(self, image_bgr: np.ndarray, patches: PatchPose | None,
             estimate: tuple[float, float, float] | None) -> np.ndarray:
        """A copy of ``image_bgr`` with the patches (filled circles) and the estimated pose
        (x, y, θ: an arrow of :data:`ARROW_M` from the position along θ) drawn on it."""
        out = np.ascontiguousarray(image_bgr).copy()
        radius = max(3, out.shape[1] // 120)
        if patches is not None:
            for uv, bgr in ((patches.front_uv, FRONT_BGR), (patches.rear_uv, REAR_BGR)):
                cv2.circle(out, _px(uv), radius + 3, RING_BGR, 2, cv2.LINE_AA)
                cv2.circle(out, _px(uv), radius + 1, bgr, 2, cv2.LINE_AA)
        if estimate is not None and all(np.isfinite(estimate)):
            x, y, th = estimate
            z = self.tracker.patch_height_m
            ends = self.project(np.array([[x, y, z], [x + ARROW_M * np.cos(th),
                                                      y + ARROW_M * np.sin(th), z]]))
            if np.all(np.isfinite(ends)):
                cv2.arrowedLine(out, _px(ends[0]), _px(ends[1]), HEADING_BGR, 2, cv2.LINE_AA,
                                tipLength=0.3)
        return out


def _px(uv) -> tuple[int, int]:
    return int(round(float(uv[0]))), int(round(float(uv[1])))


def jpeg(image_bgr: np.ndarray, quality: int) -> bytes:
    """The image as JPEG bytes."""
    ok, data = cv2.imencode(".jpg", image_bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError(f"cannot encode a {image_bgr.shape} image as JPEG")
    return data.tobytes()
