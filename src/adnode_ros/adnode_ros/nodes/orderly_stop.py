"""An orderly stop for nodes whose shutdown must not cut a callback in half (bag_recorder,
sim_bridge): SIGINT and SIGTERM only set a flag, the callback running then completes, and the
node's ``main()`` returns through its usual clean exit (``destroy_node``, ``rclpy.try_shutdown``).

rclpy's own handlers shut the context down and raise KeyboardInterrupt wherever the main thread
is, e.g. between a ``publish`` and the count of what was published, or inside a bag write.
"""

from __future__ import annotations

import signal
from collections.abc import Callable

import rclpy
import rclpy.signals
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

#: Executor wait between checks of the stop flag, wall s.
SPIN_PERIOD_S = 0.1


class StopFlag:
    """How many stop signals (SIGINT, SIGTERM) have arrived."""

    def __init__(self) -> None:
        self.count = 0

    def __call__(self, signum, frame) -> None:
        self.count += 1


def spin_until_signal(node: Node,
                      drain: Callable[[SingleThreadedExecutor, StopFlag], None] | None = None
                      ) -> None:
    """Spin ``node`` until SIGINT or SIGTERM (or an external shutdown), then run
    ``drain(executor, flag)`` if given (the context is still up: it may take what has
    arrived). Replaces rclpy's signal handlers for the rest of the process."""
    flag = StopFlag()
    rclpy.signals.uninstall_signal_handlers()
    signal.signal(signal.SIGINT, flag)
    signal.signal(signal.SIGTERM, flag)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not flag.count and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
        if drain is not None and rclpy.ok():
            drain(executor, flag)
    finally:
        executor.remove_node(node)
        executor.shutdown()
