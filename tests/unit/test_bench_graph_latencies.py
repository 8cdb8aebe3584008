"""``adnode bench graph``'s latency accounting (bench/graph.py ``latencies_ms``) on a made-up
probe record: a control frame without a path counts until the next path arrives (dropping
frames cannot lower the p99), frames before the first path (the planner's warm-up) and after
the last are left out, and the max and the stall count leave out the first second."""

from __future__ import annotations

import numpy as np
import pytest
from adnode_ros.bench.graph import PROFILES, STALL_MS, latencies_ms

NS = 1_000_000_000


def test_a_frame_without_a_path_counts_until_the_next_one_and_start_up_is_left_out():
    profile = PROFILES["diffdrive"]   # 50 fps, a control frame every second frame
    dt_ns = NS // profile.fps
    frames = [[k * dt_ns, 10.0 + k / profile.fps] for k in range(200)]   # 4 s of frames
    control = [s for s, _ in frames if (s // dt_ns) % profile.frames_per_step == 0]
    publish = dict(map(tuple, frames))
    paths = []
    for i, s in enumerate(control):
        if i in (3, 60, 61, 99):   # dropped: 61 by the next path, 99 is the last frame
            continue
        # a 10 ms path; a 300 ms stall at 0.1 s (start-up) and one at 2 s
        paths.append([s, publish[s] + (0.3 if i in (5, 50) else 0.01)])
    got = latencies_ms(profile, {"frames": frames, "paths": paths})
    assert got.control == 100 and got.planned == 96
    # from the first path (control frame 0) to the last (frame 98): frame 99 has no later path
    assert len(got.ms) == 99
    # control frame 3 waits for 4's path; 60 and 61 for 62's (control frames are 40 ms apart)
    np.testing.assert_allclose(got.ms[[3, 60, 61]], [50.0, 90.0, 50.0], atol=1e-6)
    np.testing.assert_allclose(np.delete(got.ms, [3, 5, 50, 60, 61]), 10.0, atol=1e-6)
    # max and stalls from 1 s on (control frame 25): the stall at 2 s, not the one at 0.1 s
    assert len(got.late_ms) == 99 - 25
    assert got.stalls == 1 and np.max(got.late_ms) == pytest.approx(300.0)
    assert np.sum(got.ms > STALL_MS) == 2


def test_frames_before_the_first_path_are_the_warm_up():
    profile = PROFILES["diffdrive"]
    dt_ns = NS // profile.fps
    frames = [[k * dt_ns, k / profile.fps] for k in range(20)]
    control = [s for s, _ in frames if (s // dt_ns) % profile.frames_per_step == 0]
    paths = [[s, t + 0.01] for s, t in frames if s in control[5:]]   # 5 warm-up steps
    got = latencies_ms(profile, {"frames": frames, "paths": paths})
    assert got.planned == 5 and got.control == 10 and len(got.ms) == 5
    np.testing.assert_allclose(got.ms, 10.0, atol=1e-6)


def test_a_run_without_paths_has_no_latencies():
    profile = PROFILES["diffdrive"]
    got = latencies_ms(profile, {"frames": [[0, 0.0], [NS // profile.fps, 0.02]], "paths": []})
    assert got.planned == 0 and got.control == 1 and len(got.ms) == 0 == got.stalls
