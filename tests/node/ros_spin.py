"""Spinning an executor in node tests until a condition holds (shared by tests/node)."""

from __future__ import annotations

import time
from collections.abc import Callable


def spin_until(executor, predicate: Callable[[], bool], timeout: float = 10.0,
               poll_s: float = 0.01) -> bool:
    """Spin ``executor`` in steps of ``poll_s`` (wall s) until ``predicate()`` is true or
    ``timeout`` (wall s) passes; returns the predicate's last value. An exception escaping a
    callback raises here."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        executor.spin_once(timeout_sec=poll_s)
    return bool(predicate())
