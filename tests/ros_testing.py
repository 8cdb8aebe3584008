"""What the ROS tests share (node tests in one process, system tests with processes): a free ROS
domain, spinning an executor until a condition holds, waiting for a line in a node's log, and
the system tests' one probe (:class:`ProbeNode`, its command-watching kind
:class:`CommandProbe`): a node of the test's own, on its own executor, listening to a graph
that runs in other processes."""

from __future__ import annotations

import random
import re
import time
from collections.abc import Callable, Iterable
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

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
                 exited: Callable[[], str] = lambda: "", poll_s: float = 0.05,
                 regex: bool = False, between: Callable[[float], None] | None = None) -> bool:
    """Wait until the log ``path`` holds ``text`` (a regular expression with ``regex``; True)
    or ``timeout`` wall s pass (False); ``exited()`` names the processes that ended meanwhile
    (an AssertionError then). ``between(poll_s)`` runs between the looks instead of a sleep
    (e.g. a probe's :meth:`ProbeNode.spin_for`, so its messages keep coming)."""
    found = (lambda t: re.search(text, t) is not None) if regex else (lambda t: text in t)
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.is_file() and found(path.read_text(errors="replace")):
            return True
        gone = exited()
        assert not gone, gone
        (between or time.sleep)(poll_s)
    return False


#: The probes' subscriptions: deep and reliable, so a loaded machine loses nothing.
DEEP_QOS = QoSProfile(depth=500, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE)


class ProbeNode:
    """A system test's node on its own executor (``rclpy.init`` first): subscribe with
    :meth:`listen`, spin with :meth:`spin_until` / :meth:`spin_for`, :meth:`close` at the end."""

    def __init__(self, name: str) -> None:
        self.node = rclpy.create_node(name)
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(self.node)

    def listen(self, msg_type, topic: str, callback, qos: QoSProfile = DEEP_QOS) -> None:
        self.node.create_subscription(msg_type, topic, callback, qos)

    def spin_until(self, predicate: Callable[[], bool], timeout: float = 10.0) -> bool:
        """:func:`spin_until` on the probe's executor, spinning once before the first check
        (discovery and pending messages move on even when the condition already holds)."""
        return spin_until(self.ex, predicate, timeout, poll_s=0.02, spin_first=True)

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def subscribed(self, topics: Iterable[str], node_names: set[str]) -> bool:
        """Whether every node of ``node_names`` subscribes to each of ``topics``."""
        return all(node_names <= {i.node_name for i in self.node.get_subscriptions_info_by_topic(t)}
                   for t in topics)

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()


class CommandProbe(ProbeNode):
    """Every applied command (arrival wall time, stamp ns, (linear x, angular z)), the arrival
    times of /clock and the planner's per-step sources (arrival, source)."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.applied: list[tuple[float, int, tuple[float, float]]] = []
        self.clock: list[float] = []
        self.sources: list[tuple[float, str]] = []
        self.listen(TwistStamped, "/cmd_applied", self._on_applied)
        self.listen(Clock, "/clock", lambda m: self.clock.append(time.monotonic()))
        self.listen(DiagnosticArray, "/diagnostics", self._on_diag)

    def _on_applied(self, msg: TwistStamped) -> None:
        stamp = 1_000_000_000 * msg.header.stamp.sec + msg.header.stamp.nanosec
        self.applied.append((time.monotonic(), stamp, (msg.twist.linear.x, msg.twist.angular.z)))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name == "mppi_planner" and "stamp_ns" in values:
                self.sources.append((time.monotonic(), values["source"]))

    def steps_after(self, t: float) -> int:
        """Commands applied after wall time ``t``."""
        return sum(1 for at, _, _ in self.applied if at > t)

    def planned_after(self, t: float) -> float | None:
        """Wall time of the first planned step heard after ``t``, or None."""
        return next((at for at, source in self.sources if at > t and source == "plan"), None)
