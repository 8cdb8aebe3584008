"""An orderly stop for nodes whose shutdown must not cut a callback in half (bag_recorder,
sim_bridge, random_driver): SIGINT and SIGTERM only set a flag, the callback running then
completes, and the node's ``main()`` returns through its usual clean exit (``destroy_node``,
``rclpy.try_shutdown``); :func:`wait_for_acks` lets what it published last reach its reliable
subscribers before the participant goes.

rclpy's own handlers shut the context down and raise KeyboardInterrupt wherever the main thread
is, e.g. between a ``publish`` and the count of what was published, or inside a bag write.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable, Sequence

import rclpy
import rclpy.signals
from rclpy.duration import Duration
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher

from adnode_ros.stamps import NS_PER_S

#: Executor wait between checks of the stop flag, wall s.
SPIN_PERIOD_S = 0.1
#: How long a stopping node waits for its subscribers to acknowledge what it published, wall s.
ACK_TIMEOUT_S = 2.0


class StopFlag:
    """How many stop signals (SIGINT, SIGTERM) have arrived."""

    def __init__(self) -> None:
        self.count = 0

    def __call__(self, signum, frame) -> None:
        self.count += 1


def spin_until_signal(node: Node | Sequence[Node],
                      drain: Callable[[Executor, StopFlag], None] | None = None,
                      step: Callable[[Executor, StopFlag], None] | None = None,
                      executor_class: Callable[[], Executor] = SingleThreadedExecutor) -> None:
    """Spin ``node`` (or each of several on one executor) until SIGINT or SIGTERM (or an external shutdown), then run
    ``drain(executor, flag)`` if given (the context is still up: it may take what has
    arrived). Each round is ``step(executor, flag)`` (default: one ``spin_once`` that waits at
    most ``SPIN_PERIOD_S``; the live view takes what has arrived at its own rate), on an
    ``executor_class()`` (the node container's: rclpy's events executor). Replaces rclpy's
    signal handlers for the rest of the process."""
    flag = StopFlag()
    rclpy.signals.uninstall_signal_handlers()
    signal.signal(signal.SIGINT, flag)
    signal.signal(signal.SIGTERM, flag)
    nodes = [node] if isinstance(node, Node) else list(node)
    executor = executor_class()
    for each in nodes:
        executor.add_node(each)
    try:
        while not flag.count and rclpy.ok():
            if step is None:
                executor.spin_once(timeout_sec=SPIN_PERIOD_S)
            else:
                step(executor, flag)
        if drain is not None and rclpy.ok():
            drain(executor, flag)
    finally:
        for each in nodes:
            executor.remove_node(each)
        executor.shutdown()


def wait_for_acks(publishers: Sequence[Publisher], timeout_s: float = ACK_TIMEOUT_S) -> bool:
    """Wait (at most ``timeout_s`` in all) until every reliable subscriber has acknowledged
    what ``publishers`` sent: a participant destroyed right after a publish drops the samples
    still in flight. Whether all were acknowledged."""
    deadline = time.monotonic() + timeout_s
    acked = True
    for pub in publishers:
        left = max(0.0, deadline - time.monotonic())
        acked = pub.wait_for_all_acked(Duration(nanoseconds=int(left * NS_PER_S))) and acked
    return acked
