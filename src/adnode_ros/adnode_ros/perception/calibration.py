"""Camera-to-table calibration without ROS (``adnode calibrate``): the overhead camera's pose in
odom from four or more known table points and their pixels, with ``cv2.solvePnP``.

Inputs: the camera's intrinsics (the camera_calibration YAML that ``camera_driver`` publishes as
``/camera/camera_info``) and a points file::

    # table corners / markers in odom (m; z = 0 is the table surface) and their pixels (px)
    points:
      - {name: corner_left_near, world: [-1.27, -0.635], pixel: [71.2, 364.8]}
      - {name: marker_a, world: [0.3, 0.2, 0.0], pixel: [380.5, 201.0]}

Pixels are undistorted with the intrinsics' model first (``CameraIntrinsics.normalized``), so
every model the tracker accepts works; coplanar points (the usual case: all on the table) use
``SOLVEPNP_IPPE``, others ``SOLVEPNP_SQPNP``, both refined by Levenberg–Marquardt. The result is
the world-from-camera pose in the optical convention the tracker reads (``camera_position``,
``camera_orientation`` [x, y, z, w] of ``camera_blob_tracker``); :func:`write_tracker_pose`
puts it into the tracker's params file, keeping the file's other lines and comments. The report
gives the reprojection error in pixels and, on the points' own planes, in millimetres.
"""

from __future__ import annotations

import math
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from adnode_ros.perception.camera import FISHEYE_MODELS, CameraIntrinsics, CameraPose
from adnode_ros.settings import SettingsError, read_yaml

#: Fewest correspondences solvePnP is given (the issue's "four or more known table points").
MIN_POINTS = 4
#: Points whose spread off their best-fit plane is below this (m) count as coplanar.
COPLANAR_TOL_M = 1e-6
#: The second singular value of the centred points must exceed this (m): not all on one line.
COLLINEAR_TOL_M = 1e-3
TRACKER_NODE = "camera_blob_tracker"


class CalibrationInputError(SettingsError):
    """A points file or its correspondences cannot calibrate a camera; names the problem."""


@dataclass(frozen=True)
class TablePoint:
    """A known point: its name, odom position [3] (m) and measured pixel [2] (u, v; px)."""

    name: str
    world: np.ndarray
    pixel: np.ndarray


@dataclass(frozen=True)
class CalibrationResult:
    """The estimated camera pose and how well it explains the points.

    Attributes:
        pose: world-from-camera pose (optical convention).
        quaternion_xyzw: the pose's orientation as [x, y, z, w] (w ≥ 0).
        pixel_errors: reprojection error of each point (px) [N].
        plane_errors: distance (m) between each known point and where its measured pixel's ray
            meets the plane z = that point's z [N].
        method: the solvePnP method used.
    """

    pose: CameraPose
    quaternion_xyzw: np.ndarray
    pixel_errors: np.ndarray
    plane_errors: np.ndarray
    method: str

    @property
    def rms_px(self) -> float:
        return float(np.sqrt(np.mean(self.pixel_errors ** 2)))

    @property
    def max_px(self) -> float:
        return float(np.max(self.pixel_errors))

    def summary(self, points: list[TablePoint] | None = None) -> str:
        """Human-readable report: pose, RMS / max reprojection error, per-point errors."""
        p, q = self.pose.position, self.quaternion_xyzw
        plane_rms_mm = 1e3 * float(np.sqrt(np.mean(self.plane_errors ** 2)))
        lines = [f"camera position [m]: [{p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}]",
                 f"camera orientation [x, y, z, w]: [{', '.join(f'{v:.6f}' for v in q)}]",
                 (f"reprojection error: RMS {self.rms_px:.3f} px, max {self.max_px:.3f} px; "
                  f"on the table {plane_rms_mm:.2f} mm RMS, "
                  f"{1e3 * float(np.max(self.plane_errors)):.2f} mm max "
                  f"({len(self.pixel_errors)} points, {self.method})")]
        for i, (e_px, e_m) in enumerate(zip(self.pixel_errors, self.plane_errors)):
            name = points[i].name if points else f"point {i}"
            lines.append(f"  {name}: {e_px:.3f} px, {1e3 * e_m:.2f} mm")
        return "\n".join(lines)


def resolve_config_file(name: str | Path) -> Path:
    """``name`` when it exists (or is absolute), else the file of that name in the source
    tree's config/ or the installed package's share/adnode_ros/config."""
    path = Path(name)
    if path.exists() or path.is_absolute():
        return path
    candidates = [Path(__file__).resolve().parents[2] / "config" / path]
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory("adnode_ros")) / "config" / path)
    except (ImportError, LookupError, ValueError, OSError):  # no ament index / AMENT_PREFIX_PATH
        pass
    return next((c for c in candidates if c.is_file()), path)


def read_points(path: str | Path) -> list[TablePoint]:
    """The correspondences of a points file (module docstring); CalibrationInputError names the
    file and the entry that is wrong."""
    path = Path(path)
    doc = read_yaml(path, "points file", CalibrationInputError)
    entries = doc.get("points") if isinstance(doc, dict) else None
    if not isinstance(entries, list):
        raise CalibrationInputError(f"{path}: needs a list 'points' of {{name, world: [x, y(, z)] "
                                    "m, pixel: [u, v] px}}")
    points = []
    for i, e in enumerate(entries):
        where = f"{path}: points[{i}]"
        if not isinstance(e, dict) or not {"world", "pixel"} <= set(e):
            raise CalibrationInputError(f"{where}: needs world and pixel, got {e!r}")
        try:
            world = np.asarray(e["world"], dtype=float)
            pixel = np.asarray(e["pixel"], dtype=float)
        except (TypeError, ValueError):
            raise CalibrationInputError(f"{where}: world and pixel must be numbers") from None
        if world.shape == (2,):
            world = np.append(world, 0.0)
        if world.shape != (3,) or pixel.shape != (2,) or not np.all(np.isfinite(world)) \
                or not np.all(np.isfinite(pixel)):
            raise CalibrationInputError(f"{where}: world must be 2 or 3 finite numbers (m) and "
                                        f"pixel 2 (px), got {e['world']!r} and {e['pixel']!r}")
        points.append(TablePoint(str(e.get("name", f"point {i}")), world, pixel))
    return points


def rotation_to_quaternion_xyzw(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion [x, y, z, w] (w ≥ 0) of a rotation matrix [3, 3]."""
    rvec, _ = cv2.Rodrigues(np.asarray(rotation, dtype=float))
    angle = float(np.linalg.norm(rvec))
    if angle < 1e-12:
        return np.array([0.0, 0.0, 0.0, 1.0])
    axis = rvec.reshape(3) / angle
    q = np.append(axis * math.sin(angle / 2), math.cos(angle / 2))
    return q if q[3] >= 0 else -q


def project(intrinsics: CameraIntrinsics, pose: CameraPose, world: np.ndarray) -> np.ndarray:
    """Pixels [N, 2] of world points [N, 3] (m) through the camera (its distortion included)."""
    r_cw = pose.rotation.T
    rvec, _ = cv2.Rodrigues(r_cw)
    tvec = -r_cw @ pose.position
    obj = np.asarray(world, dtype=float).reshape(-1, 1, 3)
    k, d = intrinsics.matrix, np.asarray(intrinsics.d, dtype=float)
    if intrinsics.distortion_model in FISHEYE_MODELS and np.any(d):
        px, _ = cv2.fisheye.projectPoints(obj, rvec, tvec, k, d)
    else:
        px, _ = cv2.projectPoints(obj, rvec, tvec, k, d if np.any(d) else None)
    return px.reshape(-1, 2)


def calibrate(intrinsics: CameraIntrinsics, points: list[TablePoint]) -> CalibrationResult:
    """The camera pose that best explains ``points`` (module docstring).

    Raises CalibrationInputError for fewer than four points, points on one line, or a solve
    that fails."""
    if len(points) < MIN_POINTS:
        raise CalibrationInputError(f"calibration needs at least {MIN_POINTS} known points, got "
                                    f"{len(points)}")
    world = np.array([p.world for p in points])
    pixel = np.array([p.pixel for p in points])
    centred = world - world.mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False)
    if sv[1] < COLLINEAR_TOL_M:
        raise CalibrationInputError("the known points lie on one line; use points spread over "
                                    "the table (e.g. its four corners)")
    coplanar = sv[2] < COPLANAR_TOL_M
    method = "SOLVEPNP_IPPE" if coplanar else "SOLVEPNP_SQPNP"
    norm = intrinsics.normalized(pixel).reshape(-1, 1, 2)
    eye = np.eye(3)
    ok, rvec, tvec = cv2.solvePnP(world.reshape(-1, 1, 3), norm, eye, None,
                                  flags=getattr(cv2, method))
    if not ok:
        raise CalibrationInputError(f"cv2.solvePnP ({method}) found no pose for these points")
    rvec, tvec = cv2.solvePnPRefineLM(world.reshape(-1, 1, 3), norm, eye, None, rvec, tvec)
    r_cw, _ = cv2.Rodrigues(rvec)
    pose = CameraPose(position=(-r_cw.T @ tvec).reshape(3), rotation=r_cw.T)
    pixel_err = np.linalg.norm(project(intrinsics, pose, world) - pixel, axis=1)
    plane_err = np.array([np.linalg.norm(
        pose.pixels_to_plane(intrinsics, p.pixel[None], float(p.world[2]))[0] - p.world)
        for p in points])
    plane_err = np.where(np.isfinite(plane_err), plane_err, np.inf)
    return CalibrationResult(pose, rotation_to_quaternion_xyzw(pose.rotation), pixel_err,
                             plane_err, method)


def _flow_list(values: np.ndarray, digits: int) -> str:
    return "[" + ", ".join(f"{float(v):.{digits}f}" for v in values) + "]"


def write_tracker_pose(params_path: str | Path, result: CalibrationResult,
                       out_path: str | Path | None = None, note: str = "") -> Path:
    """Write the pose into a ``camera_blob_tracker`` params file (``out_path``, default in
    place): the ``camera_position`` and ``camera_orientation`` lines are replaced (or added
    under ``ros__parameters``), every other line and comment kept; the file is written
    atomically and read back through the tracker's settings. Returns the path written."""
    from adnode_ros.perception.blob_tracker import BlobTrackerSettings
    from adnode_ros.settings import from_ros_params_file

    src = Path(params_path)
    doc = read_yaml(src, "the tracker's params file", CalibrationInputError)
    text = src.read_text(encoding="utf-8")
    if not isinstance(doc, dict) or TRACKER_NODE not in doc:
        raise CalibrationInputError(f"{src}: has no {TRACKER_NODE}: ros__parameters section")
    comment = f"  # {note}" if note else ""
    values = {"camera_position": _flow_list(result.pose.position, 6) + comment,
              "camera_orientation": _flow_list(result.quaternion_xyzw, 9)}
    lines = text.splitlines()
    params_line = next((i for i, line in enumerate(lines)
                        if re.match(r"\s+ros__parameters:\s*(#.*)?$", line)), None)
    if params_line is None:
        raise CalibrationInputError(f"{src}: no 'ros__parameters:' line under {TRACKER_NODE}")
    indent = re.match(r"\s*", lines[params_line]).group(0) + "  "
    for key, value in values.items():
        pattern = re.compile(rf"^(\s*){key}:.*$")
        hits = [i for i, line in enumerate(lines) if pattern.match(line)]
        if hits:
            for i in hits:
                lines[i] = f"{pattern.match(lines[i]).group(1)}{key}: {value}"
        else:
            lines.insert(params_line + 1, f"{indent}{key}: {value}")
    out = Path(out_path) if out_path is not None else src
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")
    try:
        settings = from_ros_params_file(BlobTrackerSettings, tmp, TRACKER_NODE)
    except SettingsError as exc:
        os.unlink(tmp)
        raise CalibrationInputError(f"{src}: the updated file does not load: {exc}") from None
    got = settings.camera_pose
    if not np.allclose(got.position, result.pose.position, atol=1e-6) or \
            not np.allclose(got.rotation, result.pose.rotation, atol=1e-6):
        os.unlink(tmp)
        raise CalibrationInputError(f"{src}: the pose written does not read back")
    os.replace(tmp, out)
    return out


def annotate(image_bgr: np.ndarray, intrinsics: CameraIntrinsics, result: CalibrationResult,
             points: list[TablePoint]) -> np.ndarray:
    """A copy of a camera frame with each measured pixel (green circle) and its reprojection
    (red cross), for checking a calibration by eye."""
    img = np.ascontiguousarray(image_bgr).copy()
    reproj = project(intrinsics, result.pose, np.array([p.world for p in points]))
    for p, r in zip(points, reproj):
        u, v = (round(float(c)) for c in p.pixel)
        cv2.circle(img, (u, v), 6, (0, 200, 0), 1, cv2.LINE_AA)
        cv2.drawMarker(img, (round(float(r[0])), round(float(r[1]))), (0, 0, 255),
                       cv2.MARKER_CROSS, 10, 1, cv2.LINE_AA)
        cv2.putText(img, p.name, (u + 8, v - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (255, 255, 255),
                    1, cv2.LINE_AA)
    return img


def summary_note(result: CalibrationResult) -> str:
    """The one-line note written beside the pose in the params file."""
    return (f"adnode calibrate: {len(result.pixel_errors)} points, reprojection RMS "
            f"{result.rms_px:.2f} px")
