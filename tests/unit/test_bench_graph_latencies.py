"""``adnode bench graph``'s latency accounting (bench/graph.py ``latencies_ms``) on a made-up
probe record: a control frame without a path counts until the next path arrives (dropping
frames cannot lower the p99), frames after the last path and in the first second (start-up,
the planner's warm-up) are left out."""

from __future__ import annotations

import numpy as np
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
    # from 1 s on (control frame 25), up to the last path (frame 98): 74 frames
    assert len(got.ms) == 74
    # control frames 60 and 61 wait for 62's path (control frames are 40 ms apart)
    np.testing.assert_allclose(got.ms[60 - 25:62 - 25], [90.0, 50.0], atol=1e-6)
    assert got.stalls == 1 and np.max(got.ms) > STALL_MS   # the one at 2 s, not at 0.1 s
    np.testing.assert_allclose(np.delete(got.ms, [50 - 25, 60 - 25, 61 - 25]), 10.0, atol=1e-6)
