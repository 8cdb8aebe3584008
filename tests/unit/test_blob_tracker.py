"""Colour-blob tracker on rendered sim frames: accuracy over random poses (arena edges included),
failures with reasons (never exceptions), the pixel -> plane geometry and calibration files."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from adnode_ros.perception import blob_tracker as bt
from adnode_ros.perception.camera import (
    CalibrationError,
    CameraIntrinsics,
    CameraPose,
    read_calibration_yaml,
)
from adnode_ros.robots.frames import wrap_angle
from adnode_ros.sim.diffdrive import PATCH_HEIGHT, PATCH_SEPARATION, DiffDriveSim

WIDTH, HEIGHT = 640, 480
N_RANDOM = 52
#: Poses on the arena's corners and edges (x, y in m), each with a random heading.
EDGE_POSITIONS = [(1, 1), (-1, 1), (1, -1), (-1, -1), (1, 0), (0, 1), (-1, 0), (0, -1),
                  (0.98, 0.5), (-0.5, -0.98)]
P95_POSITION_M = 0.005
P95_HEADING_RAD = np.deg2rad(3.0)


@pytest.fixture(scope="module")
def sim():
    s = DiffDriveSim(camera=True, width=WIDTH, height=HEIGHT)
    yield s
    s.close()


@pytest.fixture(scope="module")
def intrinsics(sim):
    return CameraIntrinsics.from_mapping(sim.camera_info())


def render_at(sim, pose) -> np.ndarray:
    sim.reset(0, np.asarray(pose, dtype=float))
    return sim.render()


def test_defaults_match_the_simulated_robot_and_camera(sim):
    info = sim.camera_info()
    pose = bt.BlobTrackerSettings().camera_pose
    np.testing.assert_allclose(pose.position, info["position"], atol=1e-12)
    np.testing.assert_allclose(pose.rotation.reshape(-1), info["rotation"], atol=1e-12)
    assert bt.SIM_PATCH_HEIGHT == PATCH_HEIGHT
    assert bt.SIM_PATCH_SEPARATION == PATCH_SEPARATION


def test_pixels_to_plane_inverts_the_sim_projection(sim, intrinsics):
    pose = bt.BlobTrackerSettings().camera_pose
    rng = np.random.default_rng(1)
    world = np.column_stack([rng.uniform(-1.1, 1.1, (20, 2)), np.full(20, PATCH_HEIGHT)])
    uv = np.array([sim.project(p) for p in world])
    np.testing.assert_allclose(pose.pixels_to_plane(intrinsics, uv, PATCH_HEIGHT), world,
                               atol=1e-9)


def test_p95_error_on_random_poses_including_the_arena_edges(sim, intrinsics):
    rng = np.random.default_rng(0)
    poses = [(x, y, rng.uniform(-np.pi, np.pi)) for x, y in EDGE_POSITIONS]
    poses += [(*rng.uniform(-1.0, 1.0, 2), rng.uniform(-np.pi, np.pi))
              for _ in range(N_RANDOM - len(poses))]
    tracker = bt.BlobTracker()
    pos_err, head_err = [], []
    for pose in poses:
        result = tracker.track(render_at(sim, pose), intrinsics)
        assert result.ok, (pose, result)
        truth = sim.state
        pos_err.append(np.hypot(result.pose.x - truth[0], result.pose.y - truth[1]))
        head_err.append(abs(wrap_angle(result.pose.theta - truth[2])))
    assert len(pos_err) >= 50
    p95_pos, p95_head = np.percentile(pos_err, 95), np.percentile(head_err, 95)
    print(f"tracker p95: {p95_pos * 1e3:.2f} mm, {np.rad2deg(p95_head):.2f} deg "
          f"over {len(poses)} poses")
    assert p95_pos <= P95_POSITION_M
    assert p95_head <= P95_HEADING_RAD


def paint_over(img: np.ndarray, uv, radius_px: int = 8) -> np.ndarray:
    """Cover a patch (centre ``uv``, px) with the floor colour next to it."""
    out = img.copy()
    u, v = (round(c) for c in uv)
    floor = out[v, u + 3 * radius_px].copy()
    out[max(v - radius_px, 0):v + radius_px + 1, max(u - radius_px, 0):u + radius_px + 1] = floor
    return out


@pytest.fixture(scope="module")
def frame(sim):
    img = render_at(sim, (0.2, -0.3, 0.4))
    front, rear = (sim.project(p) for p in sim.patch_positions())
    return img, front, rear


@pytest.mark.parametrize("which, reason", [("front", bt.REASON_FRONT_MISSING),
                                           ("rear", bt.REASON_REAR_MISSING),
                                           ("both", bt.REASON_BOTH_MISSING)])
def test_missing_patches_give_no_pose_and_say_which(frame, intrinsics, which, reason):
    img, front, rear = frame
    if which in ("front", "both"):
        img = paint_over(img, front)
    if which in ("rear", "both"):
        img = paint_over(img, rear)
    result = bt.BlobTracker().track(img, intrinsics)
    assert result.pose is None and result.reason == reason and result.detail


def test_the_unoccluded_frame_is_tracked(frame, intrinsics):
    assert bt.BlobTracker().track(frame[0], intrinsics).ok


def test_a_frame_of_noise_gives_no_pose(intrinsics):
    tracker = bt.BlobTracker()
    rng = np.random.default_rng(3)
    for _ in range(5):
        noise = rng.integers(0, 256, (HEIGHT, WIDTH, 3), dtype=np.uint8)
        result = tracker.track(noise, intrinsics)
        assert result.pose is None and result.reason in bt.REASONS


@pytest.mark.parametrize("fields, reason", [
    ((b"", 0, 0, 0, "bgr8"), bt.REASON_BAD_IMAGE),
    ((b"\0" * 30, 4, 4, 12, "bgr8"), bt.REASON_BAD_IMAGE),       # 30 bytes for 48
    ((b"\0" * 16, 4, 4, 4, "mono8"), bt.REASON_WRONG_ENCODING),
    ((b"\0" * 96, 4, 4, 24, "16UC3"), bt.REASON_WRONG_ENCODING),
])
def test_bad_images_give_a_reason_not_an_exception(intrinsics, fields, reason):
    result = bt.BlobTracker().track_buffer(*fields, intrinsics)
    assert result.pose is None and result.reason == reason


def test_zero_size_array_missing_info_and_size_mismatch(frame, intrinsics):
    tracker = bt.BlobTracker()
    assert tracker.track(np.zeros((0, 0, 3), np.uint8), intrinsics).reason == bt.REASON_BAD_IMAGE
    assert tracker.track(frame[0], None).reason == bt.REASON_NO_CAMERA_INFO
    half = frame[0][::2, ::2]
    assert tracker.track(half, intrinsics).reason == bt.REASON_SIZE_MISMATCH


def test_rgb8_and_padded_rows_decode_to_the_same_pose(frame, intrinsics):
    img = frame[0]
    tracker = bt.BlobTracker()
    want = tracker.track(img, intrinsics).pose
    rgb = np.ascontiguousarray(img[..., ::-1]).tobytes()
    assert tracker.track_buffer(rgb, WIDTH, HEIGHT, WIDTH * 3, "rgb8", intrinsics).pose == want
    padded = np.pad(img.reshape(HEIGHT, -1), ((0, 0), (0, 8))).tobytes()
    got = tracker.track_buffer(padded, WIDTH, HEIGHT, WIDTH * 3 + 8, "bgr8", intrinsics).pose
    assert got == want


def test_patches_too_far_apart_are_rejected(frame, intrinsics):
    img, front, _ = frame
    moved = paint_over(img, front)
    u, v = (round(c) for c in front)
    moved[v - 4:v + 4, u + 60:u + 68] = img[v - 4:v + 4, u - 4:u + 4]  # the red disc, 60 px on
    assert bt.BlobTracker().track(moved, intrinsics).reason == bt.REASON_SEPARATION


def test_a_plane_behind_the_camera_is_reported(frame, intrinsics):
    settings = bt.BlobTrackerSettings(patch_height_m=3.0)
    assert bt.BlobTracker(settings).track(frame[0], intrinsics).reason == bt.REASON_OFF_PLANE


@pytest.mark.parametrize("kwargs", [
    {"front_hsv_low": (200, 0, 0)}, {"rear_hsv_high": (130, 100, 255)}, {"min_area_px": 0},
    {"camera_orientation": (0, 0, 0, 0)}, {"camera_position": (0.0, 1.0)}])
def test_bad_settings_raise(kwargs):
    with pytest.raises(ValueError):
        bt.BlobTrackerSettings(**kwargs)


def test_distorted_intrinsics_undistort_back(intrinsics):
    k = np.array(intrinsics.k).reshape(3, 3)
    d = np.array([-0.2, 0.05, 0.001, -0.001, 0.0])
    distorted = CameraIntrinsics(WIDTH, HEIGHT, intrinsics.k, tuple(d), "plumb_bob")
    xy = np.array([[0.1, -0.2], [-0.3, 0.25], [0.0, 0.0]])
    uv, _ = cv2.projectPoints(np.column_stack([xy, np.ones(3)]), np.zeros(3), np.zeros(3), k, d)
    np.testing.assert_allclose(distorted.normalized(uv.reshape(-1, 2)), xy, atol=1e-5)


def test_camera_pose_rejects_bad_values():
    with pytest.raises(CalibrationError):
        CameraPose.from_position_quaternion((0, 0, 1), (0, 0, 0, 0))
    with pytest.raises(CalibrationError):
        CameraIntrinsics(640, 480, (0.0,) * 9)


def test_calibration_yaml_round_trip_and_errors(tmp_path, intrinsics):
    sample = Path(__file__).resolve().parents[2] / "src/adnode_ros/config/overhead_camera.yaml"
    cal = read_calibration_yaml(sample)
    assert (cal.width, cal.height) == (WIDTH, HEIGHT)
    np.testing.assert_allclose(cal.k, intrinsics.k, rtol=1e-9)
    bad = tmp_path / "bad.yaml"
    bad.write_text("image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, "
                   "data: [1, 2, 3]}\n")
    with pytest.raises(CalibrationError, match="camera_matrix"):
        read_calibration_yaml(bad)
    with pytest.raises(CalibrationError, match="cannot read"):
        read_calibration_yaml(tmp_path / "absent.yaml")
