"""The tracker's search window (perception/blob_tracker.py): on rendered frames of a driving
robot the windowed search gives bit for bit the poses of the whole-frame search, uses the window
on most frames and falls back to the whole frame after a jump; a larger blob outside the
window is found by the periodic whole-frame search."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest
from adnode_ros.perception import blob_tracker as bt
from adnode_ros.perception.camera import CameraIntrinsics
from adnode_ros.sim.diffdrive import DiffDriveSim

WIDTH, HEIGHT = 640, 480


@pytest.fixture(scope="module")
def frames():
    """Frames of a run: driving and turning, then a jump across the arena (a new episode),
    then driving again."""
    sim = DiffDriveSim(camera=True, width=WIDTH, height=HEIGHT)
    try:
        out = []
        sim.reset(0, np.array([0.6, -0.4, 1.0]))
        rng = np.random.default_rng(3)
        for k in range(160):
            if k == 90:
                sim.reset(1, np.array([-0.7, 0.5, -2.0]))
            sim.step(np.array([rng.uniform(0.1, 0.5), rng.uniform(-2.0, 2.0)]))
            out.append(sim.render())
        return out, CameraIntrinsics.from_mapping(sim.camera_info())
    finally:
        sim.close()


def test_the_window_gives_the_whole_frames_poses_bit_for_bit(frames):
    images, intrinsics = frames
    windowed = bt.BlobTracker()
    whole = bt.BlobTracker(replace(bt.BlobTrackerSettings(), search_margin_px=0))
    for k, img in enumerate(images):
        a, b = windowed.track(img, intrinsics), whole.track(img, intrinsics)
        assert a.ok and a == b, (k, a, b)
    assert whole.windowed == 0 and whole.whole == len(images)
    # the window on most frames; the whole frame on the first, every 30th and after the jump
    assert windowed.windowed + windowed.whole == len(images)
    assert windowed.whole >= 1 + len(images) // 30 and windowed.windowed > 0.85 * len(images)


def test_a_larger_blob_outside_the_window_is_found_by_the_periodic_whole_search(frames):
    images, intrinsics = frames
    every = bt.BlobTrackerSettings().full_search_every
    windowed, whole = bt.BlobTracker(), bt.BlobTracker(replace(bt.BlobTrackerSettings(),
                                                              search_margin_px=0))
    for img in images[:5]:
        windowed.track(img, intrinsics)
    seen = []
    for img in images[5:5 + every]:
        img = img.copy()   # a red square larger than the front patch, far from the robot
        cv2.rectangle(img, (5, 5), (40, 40), (0, 0, 255), -1)
        seen.append((windowed.track(img, intrinsics), whole.track(img, intrinsics)))
    # the whole-frame search takes the square for the front patch (an implausible pose);
    # the window ignores it until its next whole search, which agrees again
    assert all(not b.ok for _, b in seen)
    assert seen[0][0].ok and any(a == b for a, b in seen)


def test_bad_window_settings_say_what_is_wrong():
    with pytest.raises(ValueError, match="search_margin_px"):
        bt.BlobTrackerSettings(search_margin_px=-1)
    with pytest.raises(ValueError, match="full_search_every"):
        bt.BlobTrackerSettings(full_search_every=0)
