"""Tracker faults through the running camera_blob_tracker and state_estimator nodes: an occluded
patch, both patches missing, a frame of noise, wrong encodings, a zero-size image, data shorter
than its size says and an unusable camera_info. Each faulty frame publishes no pose (so no
odometry for its step), is counted under its reason in /diagnostics, and the nodes go on: the
next good frame gives a pose again."""

from __future__ import annotations

import numpy as np
import pytest
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.nodes.camera_blob_tracker import BAD_CAMERA_INFO, CameraBlobTracker
from adnode_ros.nodes.state_estimator import StateEstimatorNode
from adnode_ros.perception import blob_tracker as bt
from adnode_ros.sim.diffdrive import DiffDriveSim
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, Image

FPS = 50.0
WIDTH, HEIGHT = 320, 240
POSE = (0.3, -0.2, 0.7)
#: Pixels around a patch centre painted over with the floor (an occluding hand, a cable).
OCCLUDER_PX = 4
IMAGE_TOPIC, INFO_TOPIC = "/camera/image_raw", "/camera/camera_info"
POSE_TOPIC, ODOM_TOPIC = "/robot/pose", "/robot/odom"


def frame_stamp(k: int) -> int:
    return round(k * 1e9 / FPS)


@pytest.fixture(scope="module")
def rendered():
    """A good frame, its camera_info and the patch pixels (front, rear)."""
    sim = DiffDriveSim(camera=True, width=WIDTH, height=HEIGHT, fps=FPS)
    try:
        sim.reset(0, np.array(POSE))
        img = sim.render()
        patches = [sim.project(p) for p in sim.patch_positions()]
        info = sim.camera_info()
    finally:
        sim.close()
    return img, info, patches


def occlude(img: np.ndarray, uv) -> np.ndarray:
    out = img.copy()
    u, v = (round(c) for c in uv)
    r = OCCLUDER_PX
    out[v - r:v + r + 1, u - r:u + r + 1] = img[v, u + 3 * r]
    return out


def raw_image(data: bytes, width: int, height: int, step: int, encoding: str,
              stamp: int) -> Image:
    msg = Image()
    msg.header.stamp = conv.stamp_msg(stamp)
    msg.width, msg.height, msg.step, msg.encoding = width, height, step, encoding
    msg.data = data
    return msg


def faulty_frames(img: np.ndarray, patches) -> list[tuple[str, object]]:
    """(reason, Image builder of a stamp) for each fault."""
    noise = np.random.default_rng(5).integers(0, 256, img.shape, dtype=np.uint8)
    raw = img.tobytes()
    return [
        (bt.REASON_FRONT_MISSING, lambda s: conv.image_bgr8(occlude(img, patches[0]), s)),
        (bt.REASON_REAR_MISSING, lambda s: conv.image_bgr8(occlude(img, patches[1]), s)),
        (bt.REASON_BOTH_MISSING,
         lambda s: conv.image_bgr8(occlude(occlude(img, patches[0]), patches[1]), s)),
        ("noise", lambda s: conv.image_bgr8(noise, s)),
        (bt.REASON_WRONG_ENCODING,
         lambda s: raw_image(raw[:WIDTH * HEIGHT], WIDTH, HEIGHT, WIDTH, "mono8", s)),
        (bt.REASON_WRONG_ENCODING,
         lambda s: raw_image(raw, WIDTH, HEIGHT, 3 * WIDTH, "yuv422_yuy2", s)),
        (bt.REASON_BAD_IMAGE, lambda s: raw_image(b"", 0, 0, 0, "bgr8", s)),
        (bt.REASON_BAD_IMAGE, lambda s: raw_image(b"", 100_000, 100_000, 300_000, "bgr8", s)),
        (bt.REASON_BAD_IMAGE,
         lambda s: raw_image(raw[:len(raw) // 2], WIDTH, HEIGHT, 3 * WIDTH, "bgr8", s)),
    ]


def test_faulty_frames_give_no_pose_a_counted_reason_and_the_nodes_go_on(ros, rendered):
    img, info, patches = rendered
    tracker = ros.add(CameraBlobTracker())
    ros.add(StateEstimatorNode(parameter_overrides=[Parameter("fps", value=FPS)]))
    probe = ros.probe("tracker_fault_probe",
                      listen={POSE_TOPIC: PoseStamped, ODOM_TOPIC: Odometry,
                              "/diagnostics": DiagnosticArray},
                      publish={IMAGE_TOPIC: Image, INFO_TOPIC: CameraInfo})
    poses, odom = probe.got[POSE_TOPIC], probe.got[ODOM_TOPIC]

    def diag() -> list[dict[str, str]]:
        return probe.status("camera_blob_tracker")

    assert ros.spin_until(lambda: probe.linked(IMAGE_TOPIC, INFO_TOPIC, ODOM_TOPIC)
                          and tracker.pub_pose.get_subscription_count() >= 2)
    k = 0
    good_stamps: list[int] = []

    def send(image: Image | None, camera: CameraInfo | None = None) -> None:
        nonlocal k
        frames = tracker.counts["frames"]
        stamp = frame_stamp(k)
        probe.send(INFO_TOPIC, camera or conv.camera_info(info, stamp))
        if image is not None:
            image.header.stamp = conv.stamp_msg(stamp)
            probe.send(IMAGE_TOPIC, image)
            assert ros.spin_until(lambda: tracker.counts["frames"] == frames + 1), k
        ros.spin_for(0.05)   # let the estimator answer
        k += 1

    def good() -> None:
        n = len(poses)
        good_stamps.append(frame_stamp(k))
        send(conv.image_bgr8(img, 0))
        assert ros.spin_until(lambda: len(poses) == n + 1), f"no pose for good frame {k}"

    good()
    good()
    expected = {r: 0 for r in bt.REASONS}
    for reason, build in faulty_frames(img, patches):
        n = len(poses)
        send(build(0))
        assert len(poses) == n, f"a pose for a faulty frame ({reason})"
        if reason != "noise":
            expected[reason] += 1
        good()   # the node goes on
        good()
    # an unusable camera_info: frames until a good one comes give no pose either
    bad_info = conv.camera_info(info, 0)
    bad_info.k = [0.0] * 9
    n = len(poses)
    send(None, camera=bad_info)
    send(conv.image_bgr8(img, 0), camera=bad_info)
    assert len(poses) == n
    good()

    frames = tracker.counts["frames"]
    assert ros.spin_until(lambda: diag() and diag()[-1]["frames"] == str(frames), timeout=5.0)
    last = diag()[-1]
    for reason, count in expected.items():
        if reason not in (bt.REASON_NO_CAMERA_INFO, bt.REASON_OFF_PLANE,
                          bt.REASON_SEPARATION, bt.REASON_SIZE_MISMATCH):
            assert int(last[reason]) == count, (reason, last)
    assert int(last[BAD_CAMERA_INFO]) == 2
    # the noise frame and the frame behind the bad camera_info counted under some reason
    failures = frames - int(last["poses"])
    assert failures == sum(int(last[r]) for r in bt.REASONS) == \
        sum(expected.values()) + 2, last
    assert int(last["poses"]) == len(poses) == len(good_stamps)
    # odometry only for good frames, and always finite
    assert ros.spin_until(lambda: odom and conv.stamp_ns(odom[-1].header.stamp)
                          >= max(s for s in good_stamps if round(s * FPS / 1e9) % 2 == 0))
    for m in odom:
        assert conv.stamp_ns(m.header.stamp) in good_stamps
        p, t = m.pose.pose.position, m.twist.twist
        assert np.all(np.isfinite([p.x, p.y, t.linear.x, t.linear.y, t.angular.z]))
    print(f"\ntracker faults: {failures} faulty frames of {frames}, 0 poses from them; "
          f"diagnostics { {r: last[r] for r in bt.REASONS} }, "
          f"{BAD_CAMERA_INFO} {last[BAD_CAMERA_INFO]}")
