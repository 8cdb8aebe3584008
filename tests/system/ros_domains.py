"""A free ROS domain for system tests that start graphs: other test runs on a shared machine
use the same domains, and their messages would count as ours."""

from __future__ import annotations

import random
import time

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
