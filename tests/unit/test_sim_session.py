"""SimSession: sim-time stamps, episodes in sequence without rewinding, command sanitising."""

import numpy as np
import pytest
from adnode_ros.sim.session import NS_PER_S, SimBridgeSettings, SimSession


def test_stamps_advance_exactly_dt_and_episodes_continue_the_clock():
    s = SimSession(SimBridgeSettings(robot="msd", episode_steps=3, episodes=2,
                                     initial_state=(0.5, 0.0)))
    first = s.start()
    assert first.stamp_ns == 0 and first.episode == 0
    stamps = [first.stamp_ns]
    applied = []
    while True:
        a, out = s.advance(np.array([1.0]))
        if out is None:
            break
        if a is not None:
            applied.append(a.stamp_ns)
        stamps.append(out.stamp_ns)
    step = round(0.05 * NS_PER_S)
    # episode 0: 0, dt, 2dt, 3dt; episode 1 starts 1 s after 3dt
    assert stamps == [0, step, 2 * step, 3 * step, 3 * step + NS_PER_S,
                      4 * step + NS_PER_S, 5 * step + NS_PER_S, 6 * step + NS_PER_S]
    assert applied == [0, step, 2 * step, 3 * step + NS_PER_S, 4 * step + NS_PER_S,
                       5 * step + NS_PER_S]
    assert s.finished


def test_nan_command_becomes_the_safe_action_and_clipping_is_reported():
    s = SimSession(SimBridgeSettings(robot="msd"))
    s.start()
    a, _ = s.advance(np.array([np.nan]))
    assert a.action.tolist() == [0.0] and a.note.startswith("rejected")
    a, _ = s.advance(np.array([50.0]))
    assert a.action.tolist() == [20.0] and "clipped" in a.note
    a, _ = s.advance(np.array([1.0, 2.0]))
    assert a.action.tolist() == [0.0] and "rejected" in a.note
    assert (s.counts["steps"], s.counts["rejected"], s.counts["clipped"]) == (3, 2, 1)
    assert s.diagnostics()["last_note"] == a.note


def test_camera_frames_are_stamped_on_the_frame_grid():
    s = SimSession(SimBridgeSettings(robot="diffdrive", camera_width=160, camera_height=120))
    first = s.start()
    assert [f.stamp_ns for f in first.frames] == [0]
    _, out = s.advance(np.array([0.3, 0.0]))
    assert [f.stamp_ns for f in out.frames] == [20_000_000, 40_000_000]
    assert out.frames[0].image.shape == (120, 160, 3)
    assert out.frames[0].image.dtype == np.uint8


def test_camera_rate_must_divide_the_control_step():
    with pytest.raises(ValueError, match="whole number of frames"):
        SimBridgeSettings(robot="diffdrive", camera_fps=30.0)


def test_realtime_holds_a_command_for_its_timeout_then_applies_the_safe_action_once_counted():
    s = SimSession(SimBridgeSettings(robot="msd", mode="realtime", command_timeout_s=0.5))
    safe = np.array(s.spec.safe_action, dtype=float)
    assert np.array_equal(s.realtime_command(0), safe)           # no command yet: safe, uncounted
    s.hold(np.array([1.5]), 0)
    assert np.array_equal(s.realtime_command(int(0.5 * NS_PER_S)), [1.5])   # at the timeout
    assert np.array_equal(s.realtime_command(int(0.6 * NS_PER_S)), safe)    # past it
    assert np.array_equal(s.realtime_command(int(0.7 * NS_PER_S)), safe)
    assert s.watchdog.expirations == 1 and s.diagnostics()["safe_timeouts"] == 1
    s.hold(np.array([-0.5]), int(0.8 * NS_PER_S))
    assert np.array_equal(s.realtime_command(int(0.9 * NS_PER_S)), [-0.5])
