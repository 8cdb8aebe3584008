"""In-process rclpy test of the perception chain with real messages: rendered images ->
camera_blob_tracker -> /robot/pose -> state_estimator -> /robot/odom; diagnostics count a
missing patch; lock-step repeats; and the camera_driver publishing a video file."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.nodes.camera_blob_tracker import CameraBlobTracker
from adnode_ros.nodes.state_estimator import StateEstimatorNode
from adnode_ros.perception.blob_tracker import REASON_FRONT_MISSING
from adnode_ros.robots import get_robot
from adnode_ros.robots.frames import quat_xyzw_to_yaw, wrap_angle
from adnode_ros.sim.diffdrive import DiffDriveSim
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, Image

SPEC = get_robot("diffdrive")
FPS = 50.0
FRAME_DT = 1.0 / FPS
STEPS = 6
START = (-0.4, 0.3, 2.0)
ACTION = (0.5, 0.4)
CALIBRATION = Path(__file__).resolve().parents[2] / "src/adnode_ros/config/overhead_camera.yaml"
VIDEO_FPS = 25.0
VIDEO_SIZE = (48, 64)  # rows, columns
IMAGE_TOPIC, INFO_TOPIC = "/camera/image_raw", "/camera/camera_info"
POSE_TOPIC, ODOM_TOPIC = "/robot/pose", "/robot/odom"


def spin_until(ros, predicate, timeout: float = 10) -> bool:
    return ros.spin_until(predicate, timeout, poll_s=0.02)


def frame_stamp(k: int) -> int:
    return round(k * 1e9 / FPS)


def diag_value(probe, node_name: str, key: str) -> str | None:
    """``key`` in the latest diagnostics of ``node_name`` (None: none yet, or no such key)."""
    statuses = probe.status(node_name)
    return statuses[-1].get(key) if statuses else None


@pytest.fixture(scope="module")
def sim():
    s = DiffDriveSim(camera=True, fps=FPS)
    yield s
    s.close()


@dataclass
class Graph:
    """The nodes under test, the probe (publishes camera frames; records poses, odometry and
    diagnostics) and the ``ros`` fixture spinning them."""

    tracker: CameraBlobTracker
    estimator: StateEstimatorNode
    probe: Node
    ros: object


@pytest.fixture()
def graph(ros):
    tracker = ros.add(CameraBlobTracker())
    estimator = ros.add(StateEstimatorNode(parameter_overrides=[Parameter("fps", value=FPS)]))
    probe = ros.probe("perception_probe",
                      listen={POSE_TOPIC: PoseStamped, ODOM_TOPIC: Odometry,
                              "/diagnostics": DiagnosticArray},
                      publish={IMAGE_TOPIC: Image, INFO_TOPIC: CameraInfo})
    assert spin_until(ros, lambda: probe.linked(IMAGE_TOPIC, INFO_TOPIC, ODOM_TOPIC)
                      and tracker.pub_pose.get_subscription_count() >= 2), "no discovery"
    return Graph(tracker, estimator, probe, ros)


def publish_frame(graph, sim, img, k: int, expect_pose: bool = True) -> None:
    probe, ros = graph.probe, graph.ros
    poses = probe.got[POSE_TOPIC]
    n_poses = len(poses)
    stamp = frame_stamp(k)
    probe.send(INFO_TOPIC, conv.camera_info(sim.camera_info(), stamp))
    probe.send(IMAGE_TOPIC, conv.image_bgr8(img, stamp))
    if expect_pose:
        assert spin_until(ros, lambda: len(poses) > n_poses), f"no pose for frame {k}"
    # the estimator answers a step frame at once; give it the chance before the next frame
    spin_until(ros, lambda: False, timeout=0.05)


def rendered_run(sim):
    """Frames [(k, image, true state)] of a short drive, two frames per control step."""
    sim.reset(0, np.array(START))
    frames = [(0, sim.render(), sim.state)]
    for step in range(STEPS):
        sim.step(np.array(ACTION), render_frames=2)
        for i, (_, img) in enumerate(sim.last_frames):
            frames.append((2 * step + i + 1, img, None))
        frames[-1] = (frames[-1][0], frames[-1][1], sim.state)
    return frames


def test_images_through_tracker_and_estimator_to_odometry(graph, sim):
    probe, ros = graph.probe, graph.ros
    odom = probe.got[ODOM_TOPIC]
    frames = rendered_run(sim)
    for k, img, _ in frames:
        publish_frame(graph, sim, img, k)
    want_stamps = [frame_stamp(k) for k, _, _ in frames if k % 2 == 0]
    assert spin_until(ros, lambda: len(odom) >= len(want_stamps))
    assert [conv.stamp_ns(m.header.stamp) for m in odom] == want_stamps
    assert all(m.header.frame_id == "odom" and m.child_frame_id == "base_link"
               for m in odom)
    poses = {conv.stamp_ns(p.header.stamp): p for p in probe.got[POSE_TOPIC]}
    assert all(p.header.frame_id == "odom" for p in poses.values())

    def pose_of(k):
        p = poses[frame_stamp(k)].pose
        o = p.orientation
        return np.array([p.position.x, p.position.y,
                         quat_xyzw_to_yaw(np.array([o.x, o.y, o.z, o.w]))])

    states = [conv.state_from_odometry(SPEC, m) for m in odom]
    np.testing.assert_allclose(states[0][3:], 0.0, atol=1e-12)   # episode start: at rest
    for m, state in zip(odom[1:], states[1:]):
        k = round(conv.stamp_ns(m.header.stamp) * FPS / 1e9)
        now, before = pose_of(k), pose_of(k - 2)
        want_v = (now[:2] - before[:2]) / (2 * FRAME_DT)
        want_w = wrap_angle(now[2] - before[2]) / (2 * FRAME_DT)
        np.testing.assert_allclose(state[:3], now, atol=1e-9)
        np.testing.assert_allclose(state[3:5], want_v, atol=1e-9)   # REP-105 round trip
        np.testing.assert_allclose(state[5], want_w, atol=1e-9)
    # and the estimate follows the simulator's ground truth at the step ends
    truth = {frame_stamp(k): s for k, _, s in frames if s is not None}
    for m, state in zip(odom, states):
        np.testing.assert_allclose(state[:2], truth[conv.stamp_ns(m.header.stamp)][:2],
                                   atol=0.005)


def test_a_missing_patch_publishes_nothing_and_is_counted(graph, sim):
    probe, ros = graph.probe, graph.ros
    sim.reset(0, np.array(START))
    img = sim.render()
    publish_frame(graph, sim, img, 0)
    u, v = (round(c) for c in sim.project(sim.patch_positions()[0]))
    occluded = img.copy()
    occluded[v - 8:v + 9, u - 8:u + 9] = img[v - 8, u + 30]
    publish_frame(graph, sim, occluded, 1, expect_pose=False)
    assert spin_until(ros, lambda: diag_value(probe, "camera_blob_tracker",
                                              REASON_FRONT_MISSING) == "1",
                      timeout=3.0)
    assert len(probe.got[POSE_TOPIC]) == 1
    assert diag_value(probe, "camera_blob_tracker", "frames") == "2"


def test_a_repeated_stamp_republishes_the_stored_odometry(graph, sim):
    probe, ros = graph.probe, graph.ros
    odom = probe.got[ODOM_TOPIC]
    frames = rendered_run(sim)[:3]
    for k, img, _ in frames:
        publish_frame(graph, sim, img, k)
    assert spin_until(ros, lambda: len(odom) == 2)
    # lock-step re-publish of the last step's two frames
    for k, img, _ in frames[1:]:
        publish_frame(graph, sim, img, k)
    assert spin_until(ros, lambda: len(odom) == 3)
    spin_until(ros, lambda: False, timeout=0.2)
    assert len(odom) == 3
    assert odom[2].header.stamp == odom[1].header.stamp
    assert odom[2].twist == odom[1].twist and odom[2].pose == odom[1].pose


def test_camera_driver_publishes_a_video_file_with_its_calibration(ros, tmp_path):
    from adnode_ros.nodes.camera_driver import CameraDriver

    video = tmp_path / "run.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), VIDEO_FPS,
                             (VIDEO_SIZE[1], VIDEO_SIZE[0]))
    for level in (40, 120, 200):
        writer.write(np.full((*VIDEO_SIZE, 3), level, np.uint8))
    writer.release()
    driver = ros.add(CameraDriver(parameter_overrides=[
        Parameter("video_file", value=str(video)), Parameter("loop", value=True),
        Parameter("calibration_file", value=str(CALIBRATION))]))
    sink = ros.probe("camera_sink", listen={IMAGE_TOPIC: Image, INFO_TOPIC: CameraInfo})
    images, infos = sink.got[IMAGE_TOPIC], sink.got[INFO_TOPIC]
    assert driver.source.fps == VIDEO_FPS
    assert spin_until(ros, lambda: len(images) >= 5 and len(infos) >= 5)
    levels = [float(np.mean(conv.bgr_from_image(i))) for i in images[:5]]
    assert [round(v / 10) * 10 for v in levels] == [40, 120, 200, 40, 120]  # looped
    assert [i.header.stamp for i in images[:5]] == [c.header.stamp for c in infos[:5]]
    assert infos[0].k[0] == pytest.approx(492.0729219790311) and infos[0].width == 640


def test_a_relative_calibration_file_is_found_in_the_package_share(tmp_path, monkeypatch):
    from adnode_ros.nodes.camera_driver import resolve_config_file

    (tmp_path / "share/ament_index/resource_index/packages").mkdir(parents=True)
    (tmp_path / "share/ament_index/resource_index/packages/adnode_ros").write_text("")
    (tmp_path / "share/adnode_ros/config").mkdir(parents=True)
    (tmp_path / "share/adnode_ros/config/cam.yaml").write_text(CALIBRATION.read_text())
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    assert resolve_config_file("cam.yaml") == tmp_path / "share/adnode_ros/config/cam.yaml"
    assert resolve_config_file("absent.yaml") == Path("absent.yaml")
    monkeypatch.delenv("AMENT_PREFIX_PATH")
    assert resolve_config_file("cam.yaml") == Path("cam.yaml")
    # no ament index (PyPI wheels, adnode graph): the source tree's config/ is searched too
    shipped = resolve_config_file("overhead_camera.yaml")
    assert shipped.is_absolute() and shipped.parent.name == "config" and shipped.is_file()
