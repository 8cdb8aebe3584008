"""The callback-timing window every node's /diagnostics summarises (stamps.TimingWindow)."""

from __future__ import annotations

import pytest
from adnode_ros.stamps import TIMING_WINDOW, TimingWindow


def test_the_window_keeps_the_latest_durations_and_formats_mean_and_max_in_ms():
    window = TimingWindow("callback")
    assert window.values() == {}
    for s in (0.001, 0.003):
        window.add(s)
    assert window.values() == {"callback_mean_ms": "2.00", "callback_max_ms": "3.00"}
    for _ in range(TIMING_WINDOW):
        window.add(0.0005)
    assert len(window.samples) == TIMING_WINDOW
    assert window.values() == {"callback_mean_ms": "0.50", "callback_max_ms": "0.50"}


def test_a_timed_block_is_counted_when_it_raises():
    window = TimingWindow("odom_callback")
    with pytest.raises(RuntimeError), window.timed():
        raise RuntimeError("callback failed")
    with window.timed():
        pass
    assert len(window.samples) == 2 and all(s >= 0.0 for s in window.samples)
    assert set(window.values()) == {"odom_callback_mean_ms", "odom_callback_max_ms"}
