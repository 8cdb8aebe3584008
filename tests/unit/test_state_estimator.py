"""Finite-difference state estimator: the exact formula, when it publishes, episodes, stamp
order, lock-step repeats and lost poses (docs/architecture.md, "Frames, messages and rates")."""

from __future__ import annotations

import numpy as np
import pytest
from adnode_ros.perception import state_estimator as se

FPS = 50.0
DT_FRAME = 1.0 / FPS
FRAME_NS = 20_000_000
STEP_NS = 40_000_000


def stamp(k: int) -> int:
    """Frame k's stamp, round(k·10⁹/fps) ns."""
    return round(k * 1e9 / FPS)


def pose(k: int) -> tuple[float, float, float]:
    """A curved, non-polynomial test trajectory whose heading crosses ±π."""
    t = k * DT_FRAME
    return (0.3 * np.sin(1.3 * t) + 0.1 * t, -0.2 * np.cos(0.7 * t), np.pi - 0.5 + 2.0 * t)


def feed(est, frames, start_ns: int = 0):
    """Feed frames k (poses from ``pose``) and return {stamp: state} of what was published."""
    out = {}
    for k in frames:
        result, _ = est.add_pose(start_ns + stamp(k), *pose(k))
        if result is not None:
            out[result.stamp_ns] = result.state
    return out


def test_velocity_is_the_two_frame_difference_exactly():
    est = se.StateEstimator()
    published = feed(est, range(12))
    assert sorted(published) == [stamp(k) for k in range(0, 12, 2)]
    for k in range(2, 12, 2):
        x, y, th = pose(k)
        x2, y2, th2 = pose(k - 2)
        want = [x, y, th, (x - x2) / (2 * DT_FRAME), (y - y2) / (2 * DT_FRAME),
                ((th - th2 + np.pi) % (2 * np.pi) - np.pi) / (2 * DT_FRAME)]
        assert published[stamp(k)].tolist() == want
    # the heading wraps: ω stays small although θ crosses ±π
    assert np.all(np.abs([s[5] for s in published.values()]) < 3.0)


def test_episode_start_publishes_zero_velocity():
    published = feed(se.StateEstimator(), range(3))
    first = published[0]
    assert first[:3].tolist() == list(pose(0)) and first[3:].tolist() == [0.0, 0.0, 0.0]


def test_a_gap_longer_than_three_steps_starts_an_episode():
    est = se.StateEstimator()
    feed(est, range(6))
    gap_ns = stamp(5) + 3 * STEP_NS + FRAME_NS  # > 3·dt after the last frame, on a step frame
    assert (gap_ns // FRAME_NS) % 2 == 0
    result, event = est.add_pose(gap_ns, 0.5, 0.5, 0.0)
    assert event == se.EVENT_PUBLISHED and result.state[3:].tolist() == [0.0, 0.0, 0.0]
    assert est.episodes == 2
    # exactly 3·dt is still the same episode
    est = se.StateEstimator()
    feed(est, range(2))
    est.add_pose(stamp(1) + 3 * STEP_NS, 0.0, 0.0, 0.0)
    assert est.episodes == 1


def test_out_of_order_and_non_finite_are_rejected():
    est = se.StateEstimator()
    feed(est, range(5))
    assert est.add_pose(stamp(3) + 1, 0.0, 0.0, 0.0) == (None, se.EVENT_OUT_OF_ORDER)
    assert est.add_pose(stamp(6), np.nan, 0.0, 0.0) == (None, se.EVENT_NON_FINITE)
    # neither entered the buffer: frame 6 still differences against frame 4
    published = feed(est, [6])
    x, x4 = pose(6)[0], pose(4)[0]
    assert published[stamp(6)][3] == (x - x4) / (2 * DT_FRAME)


def test_a_repeated_stamp_republishes_the_stored_state_and_adds_nothing():
    est = se.StateEstimator()
    published = feed(est, range(5))
    # lock-step re-publishes the last step's two frames (stamps 3 and 4) with other poses
    assert est.add_pose(stamp(3), 9.0, 9.0, 0.0) == (None, se.EVENT_REPEAT_WITHOUT_STATE)
    again, event = est.add_pose(stamp(4), 9.0, 9.0, 0.0)
    assert event == se.EVENT_REPUBLISHED and again.state.tolist() == published[stamp(4)].tolist()
    # the buffer kept the first poses: frame 6 differences against the original frame 4
    nxt = feed(est, [5, 6])[stamp(6)]
    assert nxt[3] == (pose(6)[0] - pose(4)[0]) / (2 * DT_FRAME)


def test_a_lost_pose_does_not_shift_later_steps():
    est = se.StateEstimator()
    published = feed(est, [0, 1, 2, 3, 5, 6, 7, 8, 9, 10])  # frame 4 (a step frame) lost
    assert sorted(published) == [stamp(k) for k in (0, 2, 6, 8, 10)]
    # frame 6 differences against frame 4's stand-in, the latest earlier frame (5), over 1 Δt
    assert published[stamp(6)][3] == (pose(6)[0] - pose(5)[0]) / DT_FRAME
    assert est.velocity_fallbacks == 1
    assert published[stamp(8)][3] == (pose(8)[0] - pose(6)[0]) / (2 * DT_FRAME)


def test_steps_fall_on_frames_k_mod_n_with_a_60fps_camera():
    settings = se.StateEstimatorSettings(fps=60.0, control_dt_s=4 / 60)
    assert settings.frames_per_step == 4
    est = se.StateEstimator(settings)
    stamps = [round(k * 1e9 / 60) for k in range(13)]
    got = [est.add_pose(s, 0.01 * k, 0.0, 0.0)[1] for k, s in enumerate(stamps)]
    assert [k for k, e in enumerate(got) if e == se.EVENT_PUBLISHED] == [0, 4, 8, 12]


def test_live_mode_publishes_every_nth_received_frame_over_true_stamp_differences():
    est = se.StateEstimator(se.StateEstimatorSettings(mode="live"))
    start = 1_700_000_000_123_456_789  # wall-clock stamps, not on the frame grid
    jitter = [0, 19_000_000, 41_000_000, 60_000_000, 79_500_000, 101_000_000]
    speed = 0.5  # m/s along x
    results = [est.add_pose(start + j, speed * j * 1e-9, 0.0, 0.0) for j in jitter]
    published = [k for k, (_, e) in enumerate(results) if e == se.EVENT_PUBLISHED]
    assert published == [0, 2, 4]
    # frames 2 and 4 are 38.5 ms apart, not 2Δt = 40 ms: the true difference gives the speed
    assert results[4][0].state[3] == pytest.approx(speed, rel=1e-9)


@pytest.mark.parametrize("kwargs", [{"mode": "fast"}, {"fps": 0.0},
                                    {"control_dt_s": 0.001}, {"buffer_frames": 2}])
def test_bad_settings_raise(kwargs):
    with pytest.raises(ValueError):
        se.StateEstimatorSettings(**kwargs)
