"""What the ROS tests share (node tests in one process, system tests with processes): a free ROS
domain, spinning an executor until a condition holds, waiting for a line in a node's log."""

from __future__ import annotations

import random
import time
from collections.abc import Callable
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor

#: How long a domain must show no other node before a test uses it, wall s.
DOMAIN_PROBE_S = 1.0


def free_domain(rng: random.Random, low: int = 201, high: int = 232) -> int:
    """A ROS domain in [low, high] where no other node is seen for a moment (other test runs on
    a shared machine use these domains too: their messages would count as ours)."""
    for _ in range(20):
        domain = rng.randint(low, high)
        context = rclpy.context.Context()
        rclpy.init(context=context, domain_id=domain)
        try:
            node = rclpy.create_node("domain_probe", context=context)
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            end = time.monotonic() + DOMAIN_PROBE_S
            while time.monotonic() < end and len(node.get_node_names()) <= 1:
                executor.spin_once(timeout_sec=0.05)
            busy = len(node.get_node_names()) > 1
            executor.shutdown()
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)
        if not busy:
            return domain
    raise AssertionError(f"no free ROS domain in [{low}, {high}]")


def spin_until(executor, predicate: Callable[[], bool], timeout: float = 10.0,
               poll_s: float = 0.01, spin_first: bool = False) -> bool:
    """Spin ``executor`` in steps of ``poll_s`` (wall s) until ``predicate()`` is true or
    ``timeout`` (wall s) passes; returns the predicate's last value. An exception escaping a
    callback raises here. ``spin_first``: spin once before the first check, so a process test
    whose condition already holds still lets discovery and pending messages move on (the
    system tests' probes)."""
    end = time.monotonic() + timeout
    if spin_first:
        executor.spin_once(timeout_sec=poll_s)
    while time.monotonic() < end:
        if predicate():
            return True
        executor.spin_once(timeout_sec=poll_s)
    return bool(predicate())


def wait_for_log(path: Path, text: str, timeout: float,
                 exited: Callable[[], str] = lambda: "", poll_s: float = 0.05) -> bool:
    """Wait until the log ``path`` holds ``text`` (True) or ``timeout`` wall s pass (False);
    ``exited()`` names the processes that ended meanwhile (an AssertionError then)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.is_file() and text in path.read_text(errors="replace"):
            return True
        gone = exited()
        assert not gone, gone
        time.sleep(poll_s)
    return False
