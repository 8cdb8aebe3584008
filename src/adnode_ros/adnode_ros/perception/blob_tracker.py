"""Colour-blob tracker without ROS: two LED patches in an overhead image -> planar pose.

OpenCV HSV thresholding finds the front (red) and rear (blue) patch: per colour the largest
8-connected blob of at least ``min_area_px`` pixels, its centre the blob's centroid (pixel
moments). After a frame with a pose, only a window about both patches' predicted centres is
converted and searched (``search_margin_px``), the whole frame when the window misses or may
cut a patch and every ``full_search_every`` frames; a blob's centroid is computed from its own
bounding box, so window and whole frame give the same floats. Each centre's camera ray is
intersected with the plane z = ``patch_height_m`` (the patches' height above the floor,
docs/architecture.md "Camera") using the camera pose and intrinsics; the robot's position is
the mean of the two world points and its heading the direction from the rear to the front
patch. A frame that gives no pose says why (a ``REASON_*`` key) and never raises.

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
    search_margin_px: int = setting(
        24, "search only a window this far around each patch's predicted centre (the last "
        "frame's plus its last motion), px; the whole frame when a patch is not found inside "
        "it, touches its edge, or the last frame gave no pose (0 = always the whole frame)")
    full_search_every: int = setting(30, "search the whole frame at least every this many "
                                     "frames (a larger blob elsewhere is found within them)")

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
        if self.search_margin_px < 0 or self.full_search_every < 1:
            raise ValueError(f"search_margin_px must be >= 0 and full_search_every >= 1, got "
                             f"{self.search_margin_px} and {self.full_search_every}")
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


def largest_blob_centroid(mask: np.ndarray, min_area_px: int,
                          origin: tuple[int, int] = (0, 0)) -> tuple[float, float] | None:
    """Centroid (u, v; px, in the image) of the largest 8-connected blob of ``mask`` [H, W]
    with at least ``min_area_px`` pixels, or None; ``origin`` (x, y) is the mask's top-left
    corner in the image.

    The labelling runs on the bounding box of the mask's pixels only (every blob lies inside
    it, in the same scan order): a patch covers a few hundred of the frame's 300 000 pixels.
    The centroid is the mean pixel offset from the blob's own bounding box corner (an exact
    integer sum, one division) plus that corner, so it does not depend on where the mask was
    cut: a search window around the blob gives the very same floats as the whole frame."""
    x0, y0, w, h = cv2.boundingRect(mask)
    if w == 0 or h == 0:
        return None
    crop = mask[y0:y0 + h, x0:x0 + w]
    n, labels, stats, _ = cv2.connectedComponentsWithStats(crop, connectivity=8)
    if n <= 1:
        return None
    areas = stats[1:, cv2.CC_STAT_AREA]
    best = int(np.argmax(areas))
    area = int(areas[best])
    if area < min_area_px:
        return None
    left, top, bw, bh = (int(v) for v in stats[1 + best, :4])
    ys, xs = np.nonzero(labels[top:top + bh, left:left + bw] == 1 + best)
    left, top = left + x0 + origin[0], top + y0 + origin[1]
    return float(xs.sum(dtype=np.int64) / area) + left, float(ys.sum(dtype=np.int64) / area) + top


class BlobTracker:
    """Finds the two patches in a frame and returns the robot's planar pose (module docstring).

    Args:
        settings: HSV ranges, blob size, patch geometry and the camera pose.
    """

    def __init__(self, settings: BlobTrackerSettings | None = None) -> None:
        self.settings = settings or BlobTrackerSettings()
        self.camera_pose = self.settings.camera_pose
        #: The last two poses' patch centres [[front u, v], [rear u, v]] (newest last), px.
        self._centres: list[np.ndarray] = []
        self._since_full = 0
        #: Frames searched in a window / whole (a window that failed counts as whole).
        self.windowed = 0
        self.whole = 0

    def _window(self, width: int, height: int) -> tuple[int, int, int, int] | None:
        """(x0, y0, x1, y1) around both patches' predicted centres, or None: search whole."""
        s = self.settings
        if not s.search_margin_px or not self._centres or \
                self._since_full + 1 >= s.full_search_every:
            return None
        last = self._centres[-1]
        motion = last - self._centres[0] if len(self._centres) == 2 else np.zeros_like(last)
        predicted = last + motion
        reach = s.search_margin_px + float(np.abs(motion).max())
        x0, y0 = np.floor(predicted.min(axis=0) - reach).astype(int)
        x1, y1 = np.ceil(predicted.max(axis=0) + reach).astype(int) + 1
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, width), min(y1, height)
        return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None

    def _find(self, img: np.ndarray, window: tuple[int, int, int, int] | None
              ) -> tuple[tuple[float, float] | None, tuple[float, float] | None] | None:
        """The front and rear centroids in ``window`` of ``img`` (None: the whole frame); None
        when a window misses a patch or may cut a blob (a patch-coloured pixel on an edge of
        the window that is not the frame's), so the caller searches the whole frame: every blob
        a window shows then lies wholly inside it."""
        s = self.settings
        h, w = img.shape[:2]
        x0, y0, x1, y1 = window or (0, 0, w, h)
        hsv = cv2.cvtColor(img[y0:y1, x0:x1], cv2.COLOR_BGR2HSV)
        blobs = []
        for low, high in ((s.front_hsv_low, s.front_hsv_high),
                          (s.rear_hsv_low, s.rear_hsv_high)):
            mask = _hue_mask(hsv, low, high)
            if window is not None and ((x0 > 0 and mask[:, 0].any()) or
                                       (y0 > 0 and mask[0].any()) or
                                       (x1 < w and mask[:, -1].any()) or
                                       (y1 < h and mask[-1].any())):
                return None
            centre = largest_blob_centroid(mask, s.min_area_px, (x0, y0))
            if centre is None and window is not None:
                return None
            blobs.append(centre)
        return blobs[0], blobs[1]

    def track(self, image_bgr: np.ndarray, intrinsics: CameraIntrinsics | None) -> TrackResult:
        """Pose of the robot in a BGR uint8 image [H, W, 3] seen through ``intrinsics``."""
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
        result = self._locate(img, intrinsics)
        if result.ok:
            centres = np.array([result.pose.front_uv, result.pose.rear_uv])
            self._centres = [*self._centres[-1:], centres]
        else:
            self._centres = []
        return result

    def _locate(self, img: np.ndarray, intrinsics: CameraIntrinsics) -> TrackResult:
        """The pose from the patches found in a window about their predicted centres or, if
        that fails, in the whole frame (the same centroids either way: :func:`largest_blob`)."""
        s = self.settings
        window = self._window(img.shape[1], img.shape[0])
        blobs = self._find(img, window) if window is not None else None
        if blobs is None:
            blobs = self._find(img, None)
            self.whole += 1
            self._since_full = 0
        else:
            self.windowed += 1
            self._since_full += 1
        front, rear = blobs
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
