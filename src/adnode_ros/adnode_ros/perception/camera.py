"""Pinhole camera model without ROS: intrinsics (sensor_msgs/CameraInfo fields or a
camera_calibration YAML), the camera's pose in the world, and pixel -> plane intersection.

Conventions: pixel (u right, v down; px) with pixel centres at integer coordinates, as in
CameraInfo. The camera pose is world-from-camera in the ROS optical convention (z forward,
x right, y down); its orientation is a quaternion [x, y, z, w].
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from adnode_ros.robots.frames import quat_wxyz_to_rotmat
from adnode_ros.settings import SettingsError, read_yaml

#: Distortion models this module undistorts, with the coefficient counts it accepts
#: (an empty D means no distortion whatever the model says).
PINHOLE_MODELS = {"plumb_bob": (4, 5, 8, 12, 14), "rational_polynomial": (8, 12, 14)}
FISHEYE_MODELS = {"equidistant": (4,)}
SUPPORTED_MODELS = {**PINHOLE_MODELS, **FISHEYE_MODELS}
#: |ray·plane normal| below this counts as a ray parallel to the plane.
PARALLEL_EPS = 1e-9
#: The identity rectification matrix [9], row-major.
IDENTITY_R = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


class CalibrationError(SettingsError):
    """A camera calibration (CameraInfo fields or YAML file) is unusable; names the problem."""


@dataclass(frozen=True)
class CameraIntrinsics:
    """Intrinsics of one camera, as sensor_msgs/CameraInfo carries them.

    Attributes:
        width, height: image size (px); 0 = unknown (the size is then not checked).
        k: camera matrix [9], row-major (fx, 0, cx, 0, fy, cy, 0, 0, 1; px).
        d: distortion coefficients (any count the model accepts; empty = none).
        distortion_model: ``plumb_bob``, ``rational_polynomial`` or ``equidistant``.
        p: projection matrix [12], row-major (kept for completeness; the tracker works on raw
            images and uses k and d).
        r: rectification matrix [9], row-major.
    """

    width: int
    height: int
    k: tuple[float, ...]
    d: tuple[float, ...] = ()
    distortion_model: str = "plumb_bob"
    p: tuple[float, ...] = ()
    r: tuple[float, ...] = IDENTITY_R

    def __post_init__(self) -> None:
        k = np.asarray(self.k, dtype=float)
        if k.shape != (9,) or not np.all(np.isfinite(k)):
            raise CalibrationError(f"camera matrix K must be 9 finite numbers, got {self.k}")
        if not (k[0] > 0 and k[4] > 0):
            raise CalibrationError(f"camera matrix K needs fx, fy > 0, got {self.k} "
                                   "(an uncalibrated camera_info has K = 0)")
        if self.width < 0 or self.height < 0:
            raise CalibrationError(f"image size must be >= 0, got {self.width}x{self.height}")
        counts = SUPPORTED_MODELS.get(self.distortion_model)
        if self.d and counts is None:
            raise CalibrationError(f"distortion model {self.distortion_model!r} is not "
                                   f"supported; use one of {', '.join(SUPPORTED_MODELS)}")
        if self.d and len(self.d) not in counts:
            raise CalibrationError(f"distortion model {self.distortion_model} takes "
                                   f"{' or '.join(map(str, counts))} coefficients, got "
                                   f"{len(self.d)}")
        if not np.all(np.isfinite(np.asarray(self.d, dtype=float))):
            raise CalibrationError(f"distortion coefficients must be finite, got {self.d}")

    @classmethod
    def from_mapping(cls, info: dict) -> CameraIntrinsics:
        """From a dict with ``width``, ``height``, ``K`` [9] and optionally ``D``,
        ``distortion_model``, ``P`` [12], ``R`` [9] (``DiffDriveSim.camera_info()``'s keys)."""
        try:
            return cls(width=int(info["width"]), height=int(info["height"]),
                       k=tuple(float(v) for v in np.ravel(info["K"])),
                       d=tuple(float(v) for v in np.ravel(info.get("D", ()))),
                       distortion_model=str(info.get("distortion_model", "plumb_bob")),
                       p=tuple(float(v) for v in np.ravel(info.get("P", ()))),
                       r=tuple(float(v) for v in np.ravel(info.get("R", IDENTITY_R))))
        except (KeyError, TypeError, ValueError) as exc:
            if isinstance(exc, CalibrationError):
                raise
            raise CalibrationError(f"camera info is missing or has a bad field: {exc}") from exc

    @property
    def matrix(self) -> np.ndarray:
        """K as a [3, 3] array."""
        return np.asarray(self.k, dtype=float).reshape(3, 3)

    @property
    def projection(self) -> tuple[float, ...]:
        """P [12], row-major: the calibrated one, or [K | 0] when the calibration has none."""
        if self.p:
            return self.p
        k = self.k
        return (k[0], k[1], k[2], 0.0, k[3], k[4], k[5], 0.0, k[6], k[7], k[8], 0.0)

    def normalized(self, uv: np.ndarray) -> np.ndarray:
        """Undistorted normalised image coordinates [N, 2] (x/z, y/z) of pixels [N, 2]."""
        pts = np.asarray(uv, dtype=float).reshape(-1, 1, 2)
        k = self.matrix
        d = np.asarray(self.d, dtype=float)
        if not np.any(d):
            # no distortion: invert K exactly (cv2.undistortPoints would iterate in float32)
            y = (pts[:, 0, 1] - k[1, 2]) / k[1, 1]
            x = (pts[:, 0, 0] - k[0, 2] - k[0, 1] * y) / k[0, 0]
            return np.stack([x, y], axis=1)
        if self.distortion_model in FISHEYE_MODELS:
            return cv2.fisheye.undistortPoints(pts, k, d).reshape(-1, 2)
        return cv2.undistortPoints(pts, k, d).reshape(-1, 2)


@dataclass(frozen=True)
class CameraPose:
    """Camera position [3] (m) and world-from-camera rotation [3, 3] (optical convention)."""

    position: np.ndarray
    rotation: np.ndarray

    @classmethod
    def from_position_quaternion(cls, position, quat_xyzw) -> CameraPose:
        """From a position [3] (m) and a quaternion [x, y, z, w] (normalised here)."""
        pos = np.asarray(position, dtype=float)
        q = np.asarray(quat_xyzw, dtype=float)
        if pos.shape != (3,) or q.shape != (4,) or not np.all(np.isfinite(np.r_[pos, q])):
            raise CalibrationError(f"camera pose needs a finite position [3] and quaternion "
                                   f"[x, y, z, w], got {position} and {quat_xyzw}")
        norm = np.linalg.norm(q)
        if norm < 1e-9:
            raise CalibrationError(f"camera orientation quaternion has zero norm: {quat_xyzw}")
        x, y, z, w = q / norm
        return cls(pos, quat_wxyz_to_rotmat(np.array([w, x, y, z])))

    def pixels_to_plane(self, intrinsics: CameraIntrinsics, uv: np.ndarray,
                        plane_z: float) -> np.ndarray:
        """World points [N, 3] (m) where the rays through pixels ``uv`` [N, 2] meet the plane
        z = ``plane_z`` (m); rows are NaN where a ray is parallel to the plane or meets it
        behind the camera."""
        xy = intrinsics.normalized(uv)
        rays = np.column_stack([xy, np.ones(len(xy))]) @ self.rotation.T
        out = np.full((len(xy), 3), np.nan)
        dz = rays[:, 2]
        ok = np.abs(dz) > PARALLEL_EPS
        t = np.where(ok, (plane_z - self.position[2]) / np.where(ok, dz, 1.0), np.nan)
        ok &= t > 0
        out[ok] = self.position + t[ok, None] * rays[ok]
        return out


def read_calibration_yaml(path: str | Path) -> CameraIntrinsics:
    """Intrinsics from a ROS camera_calibration YAML (``image_width``, ``image_height``,
    ``camera_matrix``, ``distortion_model``, ``distortion_coefficients``,
    ``rectification_matrix``, ``projection_matrix``; matrices as {rows, cols, data})."""
    path = Path(path)
    doc = read_yaml(path, "calibration file", CalibrationError)
    if not isinstance(doc, dict):
        raise CalibrationError(f"{path}: a calibration file is a mapping of "
                               "camera_calibration keys")

    def matrix(key: str, size: int | None, required: bool = True) -> tuple[float, ...]:
        entry = doc.get(key)
        if entry is None and not required:
            return ()
        data = entry.get("data") if isinstance(entry, dict) else None
        if not isinstance(data, list) or (size is not None and len(data) != size):
            want = f"{size} values" if size is not None else "a list"
            raise CalibrationError(f"{path}: {key}.data must be {want}, got {data!r}")
        try:
            return tuple(float(v) for v in data)
        except (TypeError, ValueError) as exc:
            raise CalibrationError(f"{path}: {key}.data must be numbers: {exc}") from exc

    try:
        width, height = int(doc["image_width"]), int(doc["image_height"])
    except (KeyError, TypeError, ValueError) as exc:
        raise CalibrationError(f"{path}: image_width and image_height must be integers "
                               f"({type(exc).__name__}: {exc})") from exc
    try:
        return CameraIntrinsics(
            width=width, height=height, k=matrix("camera_matrix", 9),
            d=matrix("distortion_coefficients", None, required=False),
            distortion_model=str(doc.get("distortion_model", "plumb_bob")),
            p=matrix("projection_matrix", 12, required=False),
            r=matrix("rectification_matrix", 9, required=False) or IDENTITY_R)
    except CalibrationError as exc:
        raise CalibrationError(f"{path}: {exc}") from exc
