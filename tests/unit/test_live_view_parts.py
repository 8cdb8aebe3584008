"""The live view without ROS: the overlay projects onto the pixels the tracker reads back, the
planner's diagnostics become numbers, and messages handed in as CDR reach a protocol client as
they came, with the trail, the annotated frame and the latent derived from them."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from adnode_ros.data import messages as m
from adnode_ros.perception.blob_tracker import BlobTrackerSettings
from adnode_ros.perception.camera import CameraIntrinsics
from adnode_ros.robots import get_robot
from adnode_ros.sim.diffdrive import DiffDriveSim
from adnode_ros.viewer.client import FoxgloveClient
from adnode_ros.viewer.live import LiveView, planner_values
from adnode_ros.viewer.overlay import Overlay
from adnode_ros.viewer.settings import LiveViewSettings

TS = m.jazzy_typestore()


def test_the_overlay_projects_where_the_tracker_reads_back():
    tracker = BlobTrackerSettings()
    intrinsics = CameraIntrinsics(width=640, height=480,
                                  k=(500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0),
                                  d=(0.05, -0.01, 0.0, 0.0, 0.0))
    world = np.array([[0.3, -0.2, tracker.patch_height_m], [-0.5, 0.4, tracker.patch_height_m]])
    uv = Overlay(tracker, intrinsics).project(world)
    back = tracker.camera_pose.pixels_to_plane(intrinsics, uv, tracker.patch_height_m)
    np.testing.assert_allclose(back, world, atol=1e-6)


def test_planner_values_are_numbers_by_name():
    out = planner_values({"stamp_ns": "40000000", "source": "plan", "compute_ms": "4.93",
                          "effective_samples": "21.3", "action": "[0.1, 0.2]"})
    assert out == {"stamp_ns": 40000000, "source": "plan", "compute_ms": 4.93,
                   "effective_samples": 21.3}
    assert planner_values({"stamp_ns": "1", "source": "safe", "compute_ms": "n/a"}) == \
        {"stamp_ns": 1, "source": "safe"}


def test_bad_view_settings_say_what_is_wrong():
    for bad, word in (({"robot": "tank"}, "robot"), ({"port": 70000}, "port"),
                      ({"jpeg_quality": 0}, "jpeg_quality"), ({"image_every": 0}, "image_every")):
        with pytest.raises(ValueError, match=word):
            LiveViewSettings(**bad)


def cdr(msg, msgtype):
    return bytes(TS.serialize_cdr(msg, msgtype))


@pytest.fixture()
def served():
    view = LiveView(LiveViewSettings(port=0, image_every=1, trail_every=2))
    server = view.serve()
    client = FoxgloveClient("127.0.0.1", server.port)
    yield view, client
    client.close()
    server.stop()


def wait(predicate, timeout=10.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end and not predicate():
        time.sleep(0.02)
    return predicate()


def test_messages_are_forwarded_and_the_view_derives_its_own(served):
    view, client = served
    assert wait(lambda: len(client.subscribed()) == len(view.channels))   # all advertised
    spec = get_robot("diffdrive")
    sim = DiffDriveSim(camera=True, width=320, height=240)
    view.on_message("/camera/camera_info", cdr(m.camera_info_to_msg(sim.camera_info(), 0, TS),
                                               m.CAMERA_INFO))
    states = [np.array([0.1 * k, -0.2, 0.3, 0.0, 0.0, 0.0]) for k in range(4)]
    for k, state in enumerate(states):
        view.on_message("/robot/odom", cdr(m.state_to_odometry(spec, state, k * 40_000_000),
                                           m.ODOMETRY))
    sim.reset(0, states[-1])
    view.on_message("/camera/image_raw", cdr(m.image_to_msg(sim.render(), 120_000_000, TS),
                                             m.IMAGE))
    view.on_message("/robot/latent", cdr(m.latent_to_joint_state(np.arange(8.0), True,
                                                                 120_000_000), m.JOINT_STATE))
    assert wait(lambda: {"/robot/odom", "/view/trail", "/view/camera", "/view/latent"}
                <= set(client.counts()) and len(client.messages("/view/trail")) == 2)
    odom = [TS.deserialize_cdr(r.payload, m.ODOMETRY) for r in client.messages("/robot/odom")]
    np.testing.assert_allclose([m.odometry_to_state(spec, o) for o in odom], states)
    trail = TS.deserialize_cdr(client.messages("/view/trail")[-1].payload, "nav_msgs/msg/Path")
    assert [p.pose.position.x for p in trail.poses] == pytest.approx([0.0, 0.1, 0.2, 0.3])
    jpeg = TS.deserialize_cdr(client.messages("/view/camera")[0].payload,
                              "sensor_msgs/msg/CompressedImage")
    assert jpeg.format == "jpeg" and bytes(jpeg.data[:2]) == b"\xff\xd8"
    latent = json.loads(client.messages("/view/latent")[0].payload)
    assert latent["z"] == list(range(8)) and latent["history_complete"] is True
    assert view.counts == {"odometry": 4, "frames": 1, "annotated": 1}

