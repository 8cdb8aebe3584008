"""adnode calibrate: the camera pose from known table points (cv2.solvePnP), so that the tracker,
projecting at patch height, puts points where they are; and the tracker's params file update."""

from __future__ import annotations

import math
import shutil

import cv2
import numpy as np
import pytest
import yaml
from adnode_ros.cli import main as adnode
from adnode_ros.perception.blob_tracker import BlobTracker, BlobTrackerSettings
from adnode_ros.perception.calibration import (
    CalibrationInputError,
    TablePoint,
    calibrate,
    read_points,
    resolve_config_file,
    write_tracker_pose,
)
from adnode_ros.perception.camera import CameraIntrinsics, read_calibration_yaml
from adnode_ros.robots.frames import quat_wxyz_to_rotmat
from adnode_ros.settings import from_ros_params_file
from adnode_ros.sim.sphero import SpheroSim

INTRINSICS = read_calibration_yaml(resolve_config_file("overhead_camera.yaml"))
PATCH_HEIGHT = 0.082
#: The 9-ft table's corners and four markers on it (odom, m; z = 0 is the table surface).
TABLE_POINTS = [(-1.27, -0.635), (1.27, -0.635), (1.27, 0.635), (-1.27, 0.635),
                (-0.6, 0.2), (0.5, -0.3), (0.0, 0.45), (0.9, 0.1)]


def look_at(position, target, right_hint=(1.0, 0.0, 0.0)) -> np.ndarray:
    """World-from-optical rotation [3, 3] of a camera at ``position`` looking at ``target``."""
    z = np.asarray(target, float) - np.asarray(position, float)
    z /= np.linalg.norm(z)
    x = np.asarray(right_hint, float) - np.dot(right_hint, z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def pinhole_pixels(k: np.ndarray, position, rotation, world) -> np.ndarray:
    """Ideal pinhole pixels [N, 2] of world points [N, 3], written out by hand."""
    p = (np.asarray(world, float) - position) @ rotation   # = R^T (X − C), row by row
    return np.column_stack([k[0, 0] * p[:, 0] / p[:, 2] + k[0, 2],
                            k[1, 1] * p[:, 1] / p[:, 2] + k[1, 2]])


TRUE_POSITION = np.array([0.08, -0.12, 2.4])
TRUE_ROTATION = look_at(TRUE_POSITION, (0.0, 0.05, 0.0), right_hint=(0.98, 0.2, 0.0))


def synthetic_points(pixels_of, world_xy=TABLE_POINTS) -> list[TablePoint]:
    world = np.array([(x, y, 0.0) for x, y in world_xy])
    px = pixels_of(world)
    return [TablePoint(f"p{i}", w, p) for i, (w, p) in enumerate(zip(world, px))]


def patch_height_grid() -> np.ndarray:
    xs, ys = np.meshgrid(np.linspace(-1.2, 1.2, 7), np.linspace(-0.6, 0.6, 5))
    return np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, PATCH_HEIGHT)])


def test_recovered_pose_puts_patch_height_points_within_a_millimetre():
    k = INTRINSICS.matrix
    points = synthetic_points(lambda w: pinhole_pixels(k, TRUE_POSITION, TRUE_ROTATION, w))
    px = np.array([p.pixel for p in points])
    assert np.all((px >= 0) & (px <= [639, 479])), "the synthetic camera must see every point"
    result = calibrate(INTRINSICS, points)
    assert result.method == "SOLVEPNP_IPPE" and result.rms_px < 1e-6
    grid = patch_height_grid()
    seen = pinhole_pixels(k, TRUE_POSITION, TRUE_ROTATION, grid)   # what the camera sees
    back = result.pose.pixels_to_plane(INTRINSICS, seen, PATCH_HEIGHT)  # the tracker's way
    assert np.max(np.linalg.norm(back - grid, axis=1)) < 1e-3
    np.testing.assert_allclose(result.pose.position, TRUE_POSITION, atol=1e-6)
    np.testing.assert_allclose(result.pose.rotation, TRUE_ROTATION, atol=1e-8)
    x, y, z, w = result.quaternion_xyzw
    np.testing.assert_allclose(quat_wxyz_to_rotmat(np.array([w, x, y, z])), TRUE_ROTATION,
                               atol=1e-9)


def test_lens_distortion_is_undone_before_solving():
    d = (-0.25, 0.08, 0.001, -0.0015, 0.0)
    intr = CameraIntrinsics(640, 480, INTRINSICS.k, d, "plumb_bob")
    rvec, _ = cv2.Rodrigues(TRUE_ROTATION.T)
    tvec = -TRUE_ROTATION.T @ TRUE_POSITION

    def distorted(world):
        px, _ = cv2.projectPoints(np.asarray(world, float).reshape(-1, 1, 3), rvec, tvec,
                                  intr.matrix, np.array(d))
        return px.reshape(-1, 2)

    result = calibrate(intr, synthetic_points(distorted))
    assert result.rms_px < 1e-3
    grid = patch_height_grid()
    back = result.pose.pixels_to_plane(intr, distorted(grid), PATCH_HEIGHT)
    assert np.max(np.linalg.norm(back - grid, axis=1)) < 1e-3
    # ignoring the distortion would be centimetres off at the table's ends
    naive = calibrate(INTRINSICS, synthetic_points(distorted))
    assert naive.max_px > 5.0


def test_pixel_noise_shows_in_the_reported_error():
    k = INTRINSICS.matrix
    rng = np.random.default_rng(0)
    xy = [(x, y) for x in np.linspace(-1.2, 1.2, 4) for y in np.linspace(-0.6, 0.6, 3)]
    sigma = 0.3
    points = synthetic_points(lambda w: pinhole_pixels(k, TRUE_POSITION, TRUE_ROTATION, w)
                              + rng.normal(0.0, sigma, (len(w), 2)), xy)
    result = calibrate(INTRINSICS, points)
    # RMS residual of 24 measurements fitting 6 pose parameters: ≈ σ·√(18/24) = 0.26 px
    assert 0.15 < result.rms_px < 0.4
    grid = patch_height_grid()
    back = result.pose.pixels_to_plane(
        INTRINSICS, pinhole_pixels(k, TRUE_POSITION, TRUE_ROTATION, grid), PATCH_HEIGHT)
    # 0.3 px ≈ 1.5 mm at 2.4 m; twelve points average most of it away
    assert np.max(np.linalg.norm(back - grid, axis=1)) < 3e-3
    assert "reprojection error: RMS" in result.summary(points) and "p11:" in result.summary(points)
    assert "point 11:" in result.summary()


def test_points_off_the_table_plane_use_the_general_solver():
    k = INTRINSICS.matrix
    xy_z = [(x, y, z) for (x, y), z in zip(TABLE_POINTS, (0, 0, 0, 0, 0.05, 0.1, 0, 0.2))]
    world = np.array(xy_z, float)
    px = pinhole_pixels(k, TRUE_POSITION, TRUE_ROTATION, world)
    result = calibrate(INTRINSICS, [TablePoint(str(i), w, p)
                                    for i, (w, p) in enumerate(zip(world, px))])
    assert result.method == "SOLVEPNP_SQPNP"
    np.testing.assert_allclose(result.pose.position, TRUE_POSITION, atol=1e-6)


def test_too_few_or_collinear_points_are_refused():
    k = INTRINSICS.matrix
    pts = synthetic_points(lambda w: pinhole_pixels(k, TRUE_POSITION, TRUE_ROTATION, w))
    with pytest.raises(CalibrationInputError, match="at least 4"):
        calibrate(INTRINSICS, pts[:3])
    line = synthetic_points(lambda w: pinhole_pixels(k, TRUE_POSITION, TRUE_ROTATION, w),
                            [(x, 0.1) for x in (-1.0, -0.3, 0.2, 0.8)])
    with pytest.raises(CalibrationInputError, match="one line"):
        calibrate(INTRINSICS, line)


@pytest.mark.parametrize("text, match", [
    ("points: {a: 1}\n", "needs a list 'points'"),
    ("points:\n  - {world: [0, 0]}\n", r"points\[0\]: needs world and pixel"),
    ("points:\n  - {world: [0, 0, 0, 1], pixel: [1, 2]}\n", r"points\[0\]: world must be"),
    ("points:\n  - {world: [0, .nan], pixel: [1, 2]}\n", r"points\[0\]: world must be"),
    ("points: [\n", "not valid YAML"),
])
def test_bad_points_files_name_the_entry(tmp_path, text, match):
    f = tmp_path / "points.yaml"
    f.write_text(text)
    with pytest.raises(CalibrationInputError, match=match):
        read_points(f)


def tracker_copy(tmp_path):
    dst = tmp_path / "camera_blob_tracker.yaml"
    shutil.copy(resolve_config_file("camera_blob_tracker.yaml"), dst)
    return dst


def test_the_pose_lands_in_the_params_file_and_nothing_else_changes(tmp_path):
    k = INTRINSICS.matrix
    result = calibrate(INTRINSICS, synthetic_points(
        lambda w: pinhole_pixels(k, TRUE_POSITION, TRUE_ROTATION, w)))
    params = tracker_copy(tmp_path)
    before = params.read_text().splitlines()
    write_tracker_pose(params, result, note="adnode calibrate: test")
    after = params.read_text().splitlines()
    changed = [(a, b) for a, b in zip(before, after) if a != b]
    assert len(before) == len(after) and len(changed) == 2
    assert all(a.split(":")[0] == b.split(":")[0] for a, b in changed)
    assert "# adnode calibrate: test" in changed[0][1]
    s = from_ros_params_file(BlobTrackerSettings, params, "camera_blob_tracker")
    np.testing.assert_allclose(s.camera_pose.position, TRUE_POSITION, atol=1e-6)
    np.testing.assert_allclose(s.camera_pose.rotation, TRUE_ROTATION, atol=1e-6)
    assert s.patch_height_m == 0.082 and s.front_hsv_low == (170, 120, 80)
    # a file without the camera keys gets them under ros__parameters
    bare = tmp_path / "bare.yaml"
    bare.write_text("# mine\ncamera_blob_tracker:\n  ros__parameters:\n    min_area_px: 4\n")
    out = write_tracker_pose(bare, result, tmp_path / "new.yaml")
    doc = yaml.safe_load(out.read_text())["camera_blob_tracker"]["ros__parameters"]
    assert doc["min_area_px"] == 4 and len(doc["camera_orientation"]) == 4
    assert bare.read_text().count("camera") == 1   # the source is untouched with an out path
    with pytest.raises(CalibrationInputError, match="no camera_blob_tracker"):
        (tmp_path / "other.yaml").write_text("state_estimator:\n  ros__parameters: {}\n")
        write_tracker_pose(tmp_path / "other.yaml", result)


def test_calibrating_a_moved_sim_camera_lets_the_tracker_find_the_robot(tmp_path):
    sim = SpheroSim("layout1", camera=True)
    cam = sim.inner._cam_id
    position = np.array([0.3, -0.4, 2.3])
    rot_optical = look_at(position, (0.1, 0.05, 0.0), right_hint=(0.99, 0.14, 0.0))
    r_mj = rot_optical @ np.diag([1.0, -1.0, -1.0])   # MuJoCo cameras look along −z, y up
    q = np.zeros(4)
    import mujoco
    mujoco.mju_mat2Quat(q, r_mj.reshape(-1))
    sim.inner.model.cam_pos[cam], sim.inner.model.cam_quat[cam] = position, q
    world = [(x, y, 0.0) for x, y in TABLE_POINTS]
    pts_file = tmp_path / "points.yaml"
    pts_file.write_text(yaml.safe_dump({"points": [
        {"name": f"p{i}", "world": list(w), "pixel": list(sim.project(np.array(w)))}
        for i, w in enumerate(world)]}))
    params = tracker_copy(tmp_path)
    assert adnode(["calibrate", "--points", str(pts_file), "--params", str(params),
                   "--camera-info", "overhead_camera.yaml"]) == 0
    settings = from_ros_params_file(BlobTrackerSettings, params, "camera_blob_tracker")
    np.testing.assert_allclose(settings.camera_pose.position, position, atol=1e-5)
    tracker = BlobTracker(settings)
    for pose in ((-0.9, 0.3, 0.5), (0.8, -0.4, -2.5)):
        sim.reset(0, np.array(pose))
        got = tracker.track(sim.render(), INTRINSICS).pose
        assert got is not None
        assert math.hypot(got.x - pose[0], got.y - pose[1]) < 5e-3
    # the default (overhead) pose would be far off for the moved camera
    wrong = BlobTracker(BlobTrackerSettings()).track(sim.render(), INTRINSICS).pose
    assert wrong is None or math.hypot(wrong.x - 0.8, wrong.y + 0.4) > 0.05


def test_cli_refuses_a_bad_fit_and_leaves_the_file_alone(tmp_path, capsys):
    k = INTRINSICS.matrix
    rng = np.random.default_rng(1)
    pts = synthetic_points(lambda w: pinhole_pixels(k, TRUE_POSITION, TRUE_ROTATION, w)
                           + rng.normal(0, 2.0, (len(w), 2)))
    pts_file = tmp_path / "points.yaml"
    pts_file.write_text(yaml.safe_dump({"points": [
        {"name": p.name, "world": p.world.tolist(), "pixel": p.pixel.tolist()} for p in pts]}))
    params = tracker_copy(tmp_path)
    before = params.read_text()
    assert adnode(["calibrate", "--points", str(pts_file), "--params", str(params),
                   "--max-error-px", "0.5"]) == 1
    assert "exceeds --max-error-px" in capsys.readouterr().err
    assert params.read_text() == before
    frame = tmp_path / "frame.png"
    cv2.imwrite(str(frame), np.zeros((480, 640, 3), np.uint8))
    out = tmp_path / "tracker_cal.yaml"
    assert adnode(["calibrate", "--points", str(pts_file), "--params", str(params),
                   "--out", str(out), "--image", str(frame)]) == 0
    assert (tmp_path / "frame.calibration.png").is_file() and out.is_file()
    assert params.read_text() == before
