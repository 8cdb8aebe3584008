"""Fixtures shared by the in-process node tests: an untrained checkpoint (``model_dir``), and a
ROS context with one executor — ``ros`` per test, ``ros_module`` per module (``ros_init_args``
gives ``rclpy.init`` its arguments) — whose ``probe`` makes the generic test node ``Probe``."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager

import pytest
import rclpy
import torch
from adnode_ros.dynamics import create_model, save_model
from adnode_ros.node_support.runtime import LOCKSTEP_QOS
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.exceptions import InvalidHandle
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from ros_testing import spin_until

DIAGNOSTICS = "/diagnostics"


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    """An untrained AD-NODE Phase 2 diff-drive checkpoint (history latent, M = 5): the node
    logic under test does not need a good model."""
    path = tmp_path_factory.mktemp("model") / "adnode_p2"
    torch.manual_seed(0)
    save_model(create_model("diffdrive", "adnode_p2"), path)
    return path


class Probe(Node):
    """A test node: every message of each ``listen`` topic goes to ``got[topic]`` in arrival
    order (its ``time.monotonic()`` at arrival to ``arrival[topic]``); ``pub[topic]`` is the
    publisher of each ``publish`` topic. The subscriptions are created first, then the
    publishers, each in the order given, all with ``qos``. A ``/diagnostics`` topic listened
    to is also read by status name (:meth:`status`)."""

    def __init__(self, name: str, listen: Mapping[str, type] | None = None,
                 publish: Mapping[str, type] | None = None,
                 qos: QoSProfile = LOCKSTEP_QOS) -> None:
        super().__init__(name)
        listen, publish = dict(listen or {}), dict(publish or {})
        self.got: dict[str, list] = {topic: [] for topic in listen}
        self.arrival: dict[str, list[float]] = {topic: [] for topic in listen}
        self._statuses: list[tuple[str, dict[str, str]]] = []
        for topic, msg_type in listen.items():
            self.create_subscription(msg_type, topic,
                                     lambda msg, t=topic: self._record(t, msg), qos)
        self.pub = {topic: self.create_publisher(msg_type, topic, qos)
                    for topic, msg_type in publish.items()}

    def _record(self, topic: str, msg) -> None:
        self.arrival[topic].append(time.monotonic())
        self.got[topic].append(msg)
        if topic == DIAGNOSTICS and isinstance(msg, DiagnosticArray):
            for status in msg.status:
                values = {kv.key: kv.value for kv in status.values}
                assert "message" not in values, f"{status.name}: a value named 'message'"
                self._statuses.append((status.name, dict(values, message=status.message)))

    def send(self, topic: str, msg) -> None:
        """Publish ``msg`` on ``topic`` (one of the ``publish`` topics)."""
        self.pub[topic].publish(msg)

    def status(self, name: str) -> list[dict[str, str]]:
        """The values of every ``/diagnostics`` status named ``name`` so far, in arrival order,
        each a ``{key: value}`` dict with the status message under ``"message"``."""
        return [values for status_name, values in self._statuses if status_name == name]

    def linked(self, *topics: str) -> bool:
        """Whether each of ``topics`` (default: all of the probe's) is linked: a topic the probe
        publishes has a matched subscription (``get_subscription_count() > 0``), a topic it
        listens to has a publisher (``count_publishers > 0``); one it does both is checked both
        ways."""
        for topic in topics or (*self.pub, *self.got):
            if topic in self.pub and self.pub[topic].get_subscription_count() == 0:
                return False
            if topic in self.got and self.count_publishers(topic) == 0:
                return False
        return True

    def clear(self, *topics: str) -> None:
        """Forget what came on ``topics`` (default: every listened topic)."""
        for topic in topics or tuple(self.got):
            self.got[topic].clear()
            self.arrival[topic].clear()
            if topic == DIAGNOSTICS:
                self._statuses.clear()


def alive(node: Node) -> bool:
    """Whether ``node`` is not destroyed yet (rclpy keeps ``handle`` after ``destroy_node``,
    which then raises InvalidHandle when used)."""
    if node.handle is None:
        return False
    try:
        with node.handle:
            return True
    except InvalidHandle:
        return False


class RosTest:
    """One ``SingleThreadedExecutor`` and the nodes a test adds to it (destroyed at the end
    unless the test destroyed them itself)."""

    def __init__(self) -> None:
        self.executor = SingleThreadedExecutor()
        self.nodes: list[Node] = []

    def add(self, node: Node) -> Node:
        """Add ``node`` to the executor; it is destroyed at teardown. Returns ``node``."""
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def probe(self, name: str, listen: Mapping[str, type] | None = None,
              publish: Mapping[str, type] | None = None,
              qos: QoSProfile = LOCKSTEP_QOS) -> Probe:
        """A :class:`Probe` named ``name``, added to the executor."""
        return self.add(Probe(name, listen, publish, qos))

    def spin_until(self, predicate: Callable[[], bool], timeout: float = 10.0,
                   poll_s: float = 0.01) -> bool:
        """:func:`spin_until` on the executor."""
        return spin_until(self.executor, predicate, timeout, poll_s)

    def spin_for(self, seconds: float) -> None:
        """Spin the executor for ``seconds`` (wall s)."""
        self.spin_until(lambda: False, timeout=seconds)

    def close(self) -> None:
        """Shut the executor down, then destroy each node still alive, in the order added."""
        self.executor.shutdown()
        for node in self.nodes:
            if alive(node):
                node.destroy_node()


@contextmanager
def ros_context(args: list[str] | None = None) -> Iterator[RosTest]:
    """``rclpy.init(args=args)``, a :class:`RosTest`, then its close and
    ``rclpy.try_shutdown()`` (also when the body raises)."""
    rclpy.init(args=args)
    try:
        ros = RosTest()
        try:
            yield ros
        finally:
            ros.close()
    finally:
        rclpy.try_shutdown()


@pytest.fixture(scope="module")
def ros_init_args() -> list[str] | None:
    """The arguments of ``rclpy.init`` for ``ros`` and ``ros_module`` (None: none); a test
    module overrides this fixture to give the context e.g. ``--ros-args --params-file``."""
    return None


@pytest.fixture()
def ros(ros_init_args) -> Iterator[RosTest]:
    """A ROS context for one test (one module uses this or ``ros_module``, not both)."""
    with ros_context(ros_init_args) as context:
        yield context


@pytest.fixture(scope="module")
def ros_module(ros_init_args) -> Iterator[RosTest]:
    """A ROS context shared by the tests of a module (for module-scoped node fixtures)."""
    with ros_context(ros_init_args) as context:
        yield context
