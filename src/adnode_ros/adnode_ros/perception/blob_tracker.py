"""Colour-blob tracker without ROS: two LED patches in an overhead image -> planar pose.

OpenCV HSV thresholding finds the front (red) and rear (blue) patch: per colour the largest
8-connected blob of at least ``min_area_px`` pixels, its centre the blob's centroid (pixel
moments). Each centre's camera ray is intersected with the plane z = ``patch_height_m`` (the
patches' height above the floor, docs/architecture.md "Camera") using the camera pose and
intrinsics; the
robot's position is the mean of the two world points and its heading the direction from the rear
to the front patch. A frame that gives no pose says why (a ``REASON_*`` key) and never raises.

The defaults match the simulated diff-drive (sim/diffdrive.py, sim/assets/diffdrive.xml): pure
red and blue emissive discs 0.1 m apart whose top faces sit 0.082 m above the floor, seen by
the "overhead" camera 2.5 m above the arena centre looking straight down.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from adnode_ros.perception.camera import CameraIntrinsics, CameraPose
from adnode_ros.settings import setting

#: OpenCV HSV ranges: hue 0..179, saturation and value 0..255.
HUE_MAX = 179
SV_MAX = 255
#: Height (m) of the patches' top faces above the floor (sim.diffdrive.PATCH_HEIGHT).
SIM_PATCH_HEIGHT = 0.082
#: Front-to-rear patch distance (m) (sim.diffdrive.PATCH_SEPARATION).
SIM_PATCH_SEPARATION = 0.1
#: The simulated overhead camera: position (m) and world-from-optical quaternion [x, y, z, w]
#: (looking straight down: a half turn about x), as DiffDriveSim.camera_info() reports them.
SIM_CAMERA_POSITION = (0.0, 0.0, 2.5)
SIM_CAMERA_ORIENTATION = (1.0, 0.0, 0.0, 0.0)
#: Image encodings the tracker accepts (3 channels, 8 bit).
ENCODINGS = ("bgr8", "rgb8")
CHANNELS = 3

REASON_BAD_IMAGE = "bad_image"
REASON_WRONG_ENCODING = "wrong_encoding"
REASON_NO_CAMERA_INFO = "no_camera_info"
REASON_SIZE_MISMATCH = "camera_info_size_mismatch"
REASON_FRONT_MISSING = "front_patch_missing"
REASON_REAR_MISSING = "rear_patch_missing"
REASON_BOTH_MISSING = "both_patches_missing"
REASON_OFF_PLANE = "ray_misses_plane"
REASON_SEPARATION = "implausible_patch_separation"
#: Every reason a frame may give no pose, in the order diagnostics list them.
REASONS = (REASON_BAD_IMAGE, REASON_WRONG_ENCODING, REASON_NO_CAMERA_INFO,
           REASON_SIZE_MISMATCH, REASON_FRONT_MISSING, REASON_REAR_MISSING,
           REASON_BOTH_MISSING, REASON_OFF_PLANE, REASON_SEPARATION)


@dataclass(frozen=True)
class BlobTrackerSettings:
    """Settings of the colour-blob tracker (ROS parameters of ``camera_blob_tracker``)."""

    front_hsv_low: tuple[int, ...] = setting(
        (170, 120, 80), "front patch HSV lower bound [h 0..179, s, v 0..255]; a lower hue above "
        "the upper one wraps through 0 (red)")
    front_hsv_high: tuple[int, ...] = setting((10, 255, 255), "front patch HSV upper bound")
    rear_hsv_low: tuple[int, ...] = setting((110, 120, 80), "rear patch HSV lower bound")
    rear_hsv_high: tuple[int, ...] = setting((130, 255, 255), "rear patch HSV upper bound")
    min_area_px: int = setting(6, "smallest blob counted as a patch, pixels")
    patch_height_m: float = setting(SIM_PATCH_HEIGHT, "height of the patches above the floor, "
                                    "m (the plane the pixel rays are intersected with)")
    patch_separation_m: float = setting(SIM_PATCH_SEPARATION,
                                        "distance between the front and rear patch centres, m")
    separation_tolerance_m: float = setting(
        0.03, "reject a detection whose patch distance differs from patch_separation_m by "
        "more than this, m (0 = no check)")
    camera_position: tuple[float, ...] = setting(SIM_CAMERA_POSITION,
                                                 "camera position in odom [x, y, z], m")
    camera_orientation: tuple[float, ...] = setting(
        SIM_CAMERA_ORIENTATION, "world-from-camera-optical quaternion [x, y, z, w] (optical: "
        "z forward, x right, y down)")

    def __post_init__(self) -> None:
        for name in ("front_hsv_low", "front_hsv_high", "rear_hsv_low", "rear_hsv_high"):
            hsv = getattr(self, name)
            if len(hsv) != 3 or not (0 <= hsv[0] <= HUE_MAX) or \
                    not all(0 <= c <= SV_MAX for c in hsv[1:]):
                raise ValueError(f"{name} must be [h 0..{HUE_MAX}, s 0..{SV_MAX}, "
                                 f"v 0..{SV_MAX}], got {list(hsv)}")
        for low, high in ((self.front_hsv_low, self.front_hsv_high),
                          (self.rear_hsv_low, self.rear_hsv_high)):
            if low[1] > high[1] or low[2] > high[2]:
                raise ValueError(f"HSV range {list(low)}..{list(high)}: saturation and value "
                                 "lower bounds must not exceed the upper ones")
        if self.min_area_px < 1:
            raise ValueError(f"min_area_px must be >= 1, got {self.min_area_px}")
        if self.patch_separation_m <= 0 or self.separation_tolerance_m < 0:
            raise ValueError("patch_separation_m must be > 0 and separation_tolerance_m >= 0")
        CameraPose.from_position_quaternion(self.camera_position, self.camera_orientation)

    @property
    def camera_pose(self) -> CameraPose:
        """The camera's pose in odom."""
        return CameraPose.from_position_quaternion(self.camera_position,
                                                   self.camera_orientation)


@dataclass(frozen=True)
class PatchPose:
    """A tracked robot: position (m) and heading θ (rad, in (-π, π]) in odom, and the two
    patch centres in the image (u, v; px)."""

    x: float
    y: float
    theta: float
    front_uv: tuple[float, float]
    rear_uv: tuple[float, float]


@dataclass(frozen=True)
class TrackResult:
    """The pose of one frame, or None with ``reason`` (a ``REASON_*`` key) and a detail."""

    pose: PatchPose | None
    reason: str = ""
    detail: str = ""

    @property
    def ok(self) -> bool:
        return self.pose is not None


def _fail(reason: str, detail: str) -> TrackResult:
    return TrackResult(None, reason, detail)


def decode_image(data: bytes | memoryview, width: int, height: int, step: int,
                 encoding: str) -> np.ndarray | TrackResult:
    """A BGR uint8 image [height, width, 3] from sensor_msgs/Image fields, or the failed
    TrackResult (wrong encoding, zero size, data not matching the size)."""
    if encoding not in ENCODINGS:
        return _fail(REASON_WRONG_ENCODING,
                     f"encoding {encoding!r}; the tracker needs {' or '.join(ENCODINGS)}")
    buf = np.frombuffer(data, dtype=np.uint8)
    if width <= 0 or height <= 0 or step < width * CHANNELS or buf.size != height * step:
        return _fail(REASON_BAD_IMAGE, f"image {width}x{height} step {step} with "
                     f"{buf.size} data bytes")
    img = buf.reshape(height, step)[:, :width * CHANNELS].reshape(height, width, CHANNELS)
    return img[..., ::-1] if encoding == "rgb8" else img


def _hue_mask(hsv: np.ndarray, low: tuple[int, ...], high: tuple[int, ...]) -> np.ndarray:
    """uint8 mask of pixels inside an HSV range whose hue may wrap through 0."""
    if low[0] <= high[0]:
        return cv2.inRange(hsv, np.array(low), np.array(high))
    upper = cv2.inRange(hsv, np.array(low), np.array((HUE_MAX, high[1], high[2])))
    lower = cv2.inRange(hsv, np.array((0, low[1], low[2])), np.array(high))
    return cv2.bitwise_or(upper, lower)


def largest_blob_centroid(mask: np.ndarray, min_area_px: int) -> tuple[float, float] | None:
    """Centroid (u, v; px) of the largest 8-connected blob of ``mask`` [H, W] with at least
    ``min_area_px`` pixels, or None.

    The labelling runs on the bounding box of the mask's pixels only (every blob lies inside
    it, in the same scan order): a patch covers a few hundred of the frame's 300 000 pixels,
    so this is most of the tracker's time saved."""
    x0, y0, w, h = cv2.boundingRect(mask)
    if w == 0 or h == 0:
        return None
    n, _, stats, centroids = cv2.connectedComponentsWithStats(mask[y0:y0 + h, x0:x0 + w],
                                                              connectivity=8)
    if n <= 1:
        return None
    areas = stats[1:, cv2.CC_STAT_AREA]
    best = int(np.argmax(areas))
    if areas[best] < min_area_px:
        return None
    u, v = centroids[1 + best]
    return float(u) + x0, float(v) + y0


class BlobTracker:
    """Finds the two patches in a frame and returns the robot's planar pose (module docstring).

    Args:
        settings: HSV ranges, blob size, patch geometry and the camera pose.
    """

    def __init__(self, settings: BlobTrackerSettings | None = None) -> None:
        self.settings = settings or BlobTrackerSettings()
        self.camera_pose = self.settings.camera_pose

    def track(self, image_bgr: np.ndarray, intrinsics: CameraIntrinsics | None) -> TrackResult:
        """Pose of the robot in a BGR uint8 image [H, W, 3] seen through ``intrinsics``."""
        s = self.settings
        img = np.asarray(image_bgr)
        if img.ndim != 3 or img.shape[2] != CHANNELS or img.dtype != np.uint8 or img.size == 0:
            return _fail(REASON_BAD_IMAGE, f"expected a non-empty uint8 [H, W, 3] image, got "
                         f"{img.dtype} {img.shape}")
        if intrinsics is None:
            return _fail(REASON_NO_CAMERA_INFO, "no camera_info received yet")
        h, w = img.shape[:2]
        known_size = intrinsics.width and intrinsics.height
        if known_size and (intrinsics.width, intrinsics.height) != (w, h):
            return _fail(REASON_SIZE_MISMATCH, f"image {w}x{h}, camera_info "
                         f"{intrinsics.width}x{intrinsics.height}")
        hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
        front = largest_blob_centroid(_hue_mask(hsv, s.front_hsv_low, s.front_hsv_high),
                                      s.min_area_px)
        rear = largest_blob_centroid(_hue_mask(hsv, s.rear_hsv_low, s.rear_hsv_high),
                                     s.min_area_px)
        if front is None or rear is None:
            reason = REASON_BOTH_MISSING if front is None and rear is None else \
                REASON_FRONT_MISSING if front is None else REASON_REAR_MISSING
            return _fail(reason, f"no blob of >= {s.min_area_px} px in the patch colour range")
        world = self.camera_pose.pixels_to_plane(intrinsics, np.array([front, rear]),
                                                 s.patch_height_m)
        if not np.all(np.isfinite(world)):
            return _fail(REASON_OFF_PLANE, f"the rays through {front} and {rear} px do not "
                         f"meet the plane z = {s.patch_height_m} m in front of the camera")
        d = world[0, :2] - world[1, :2]
        separation = float(np.hypot(*d))
        if s.separation_tolerance_m and \
                abs(separation - s.patch_separation_m) > s.separation_tolerance_m:
            return _fail(REASON_SEPARATION, f"patches {separation:.3f} m apart, expected "
                         f"{s.patch_separation_m} ± {s.separation_tolerance_m} m")
        x, y = (world[0, :2] + world[1, :2]) / 2.0
        return TrackResult(PatchPose(float(x), float(y), float(np.arctan2(d[1], d[0])),
                                     front, rear))

    def track_buffer(self, data: bytes | memoryview, width: int, height: int, step: int,
                     encoding: str, intrinsics: CameraIntrinsics | None) -> TrackResult:
        """Pose from sensor_msgs/Image fields (``decode_image``, then ``track``)."""
        img = decode_image(data, width, height, step, encoding)
        if isinstance(img, TrackResult):
            return img
        return self.track(img, intrinsics)
