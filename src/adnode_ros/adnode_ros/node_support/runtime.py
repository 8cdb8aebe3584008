"""Shared node plumbing: QoS profiles, steady-clock timers, diagnostics, the ``main()`` idiom."""

from __future__ import annotations

import faulthandler
import importlib
import os
import re
import signal
import sys
import threading
from collections.abc import Callable, Sequence

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from adnode_ros.node_support.orderly_stop import spin_until_signal, wait_for_acks
from adnode_ros.node_support.parameters import check_params_files, use_command_line
from adnode_ros.settings import SettingsError
from adnode_ros.stamps import NS_PER_S

#: Lock-step topics: reliable, keep-last 10 (docs/architecture.md, "Lock-step").
LOCKSTEP_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.RELIABLE)

STEADY_CLOCK = Clock(clock_type=ClockType.STEADY_TIME)
#: Period of every node's /diagnostics summary, wall s.
DIAGNOSTICS_PERIOD_S = 1.0
#: How long an exiting node waits for its last messages to be acknowledged, wall s.
EXIT_ACK_TIMEOUT_S = 1.0
#: A node still exiting this long after its stop began prints every thread's Python stack to
#: its log (before graph.stop_graph's SIGTERM at 5 s): where a teardown hangs is then on record.
STUCK_EXIT_DUMP_S = 3.0
#: A teardown (rclpy's destroy_node / shutdown) still running this long after the node's own
#: work ended is a middleware hang (seen once in 60 Ctrl-C runs: destroy_node never returned):
#: the node then exits 0 itself, before graph.stop_graph's SIGTERM (5 s) and SIGKILL (10 s).
STUCK_TEARDOWN_EXIT_S = 4.0


def _exit_after_stuck_teardown() -> None:
    print(f"warning: rclpy teardown did not finish in {STUCK_TEARDOWN_EXIT_S:g} s (stacks "
          "above); exiting", file=sys.stderr, flush=True)
    sys.stdout.flush()
    os._exit(0)


def wall_timer(node: Node, period_s: float, callback: Callable[[], None]):
    """A timer on the steady wall clock, whatever ``use_sim_time`` says."""
    return node.create_timer(period_s, callback, clock=STEADY_CLOCK)


def wall_now_s() -> float:
    """Steady wall-clock time in seconds."""
    return STEADY_CLOCK.now().nanoseconds / NS_PER_S


def wall_now_ns() -> int:
    """Steady wall-clock time in nanoseconds."""
    return STEADY_CLOCK.now().nanoseconds


def diagnostics_publisher(node: Node, summary: Callable[[], None],
                          qos: QoSProfile = LOCKSTEP_QOS):
    """The node's ``/diagnostics`` publisher, and a steady :data:`DIAGNOSTICS_PERIOD_S` timer
    that calls ``summary`` (which publishes the node's summary on it)."""
    pub = node.create_publisher(DiagnosticArray, "/diagnostics", qos)
    wall_timer(node, DIAGNOSTICS_PERIOD_S, summary)
    return pub


#: The key of a node's summary status listing its subscriptions that match no publisher.
INPUTS_WITHOUT_PUBLISHER = "inputs_without_publisher"


def inputs_without_publisher(node: Node) -> str:
    """The node's subscribed topics that no publisher matches yet, sorted, comma-separated
    ("" when every input is matched): discovery is per pair of participants, so another node
    seeing a publisher and this subscription does not mean they have matched each other."""
    return ",".join(sorted({sub.topic_name for sub in node.subscriptions
                            if sub.get_publisher_count() == 0}))


def note_input_reports(msg: DiagnosticArray, reports: dict[str, str],
                       names: Sequence[str] | None = None) -> None:
    """Keep in ``reports`` (node name -> value) each status's :data:`INPUTS_WITHOUT_PUBLISHER`,
    the latest per node, of the statuses named in ``names`` (None: every one); a status
    without the key (not a periodic summary) leaves the node's last report as it is."""
    for status in msg.status:
        if names is None or status.name in names:
            for kv in status.values:
                if kv.key == INPUTS_WITHOUT_PUBLISHER:
                    reports[status.name] = kv.value


def inputs_matched(unmatched: str | None, has_publisher: Callable[[str], bool]) -> bool:
    """Whether a node's reported :data:`INPUTS_WITHOUT_PUBLISHER` (None: no summary heard yet)
    names no topic that ``has_publisher`` says the graph publishes: an input nobody publishes
    (e.g. the planner's /goal_pose before a goal is sent) does not count as unmatched. The one
    reading of the key, for the bridge's start gate and the bench probe."""
    return unmatched is not None and not any(
        has_publisher(topic) for topic in unmatched.split(",") if topic)


def diagnostic_array(node: Node, level: bytes, message: str, values: dict,
                     summary: bool = False) -> DiagnosticArray:
    """A DiagnosticArray with one status named after the node; a node's periodic ``summary``
    also carries :data:`INPUTS_WITHOUT_PUBLISHER`."""
    msg = DiagnosticArray()
    msg.header.stamp = node.get_clock().now().to_msg()
    status = DiagnosticStatus(level=level, name=node.get_name(), message=message,
                              hardware_id="adnode_ros")
    if summary:
        values = {**values, INPUTS_WITHOUT_PUBLISHER: inputs_without_publisher(node)}
    status.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
    msg.status = [status]
    return msg


def rcl_problem(exc: Exception) -> str:
    """An rcl error on one line, without rcl's C source locations (``, at file.c:123``)."""
    return re.sub(r",? at \S+\.c:\d+", "", " ".join(str(exc).split()))


def run_node(factory: Callable[[], Node], args=None,
             run: Callable[[Node], None] | None = None,
             exit_codes: dict[type[Exception], int] | None = None) -> int:
    """The ros2/examples ``main()`` idiom: ``run(node)`` (default
    :func:`~adnode_ros.node_support.orderly_stop.spin_until_signal`: SIGINT / SIGTERM end the spin
    between two callbacks, never inside one) until it returns, Ctrl-C or external shutdown,
    then what the node published last is given time to be acknowledged
    (:func:`~adnode_ros.node_support.orderly_stop.wait_for_acks`), exit 0; a settings error (an
    unreadable params file
    included) prints one line naming the problem and exits 2, an exception of a type in
    ``exit_codes`` one line and its code."""
    return run_nodes([(factory, None)], args, None if run is None else lambda n: run(n[0]),
                     exit_codes)


def run_nodes(factories: Sequence[tuple[Callable[[], Node], list[str] | None]], args=None,
              run: Callable[[list[Node]], None] | None = None,
              exit_codes: dict[type[Exception], int] | None = None) -> int:
    """:func:`run_node` for several nodes in one process (nodes/node_container.py): each
    (factory, its own command line or None) is made in order, then ``run(nodes)`` (default:
    one executor spins them all until SIGINT or SIGTERM); the params files of each node's own
    command line are checked as the process's are and named in its parameter errors."""
    use_command_line(args)
    # Ctrl-C ends the node however it was started: a process started with SIGINT ignored (a
    # background job of a script) would otherwise never hear it before the spin installs its
    # own handlers.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        check_params_files(sys.argv if args is None else args)
        for _, own in factories:
            check_params_files(own or [])
        rclpy.init(args=args)
    except SettingsError as exc:   # a params file that is missing or not YAML
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except _rclpy.RCLError as exc:   # what rcl rejects beyond that
        print(f"error: {rcl_problem(exc)}", file=sys.stderr)
        return 2
    nodes: list[Node] = []
    codes = tuple((exit_codes or {}).items())
    try:
        for factory, own in factories:
            if own is not None:
                use_command_line(own)
            nodes.append(factory())
        (run or spin_until_signal)(nodes)
        if rclpy.ok():
            wait_for_acks([p for node in nodes for p in node.publishers], EXIT_ACK_TIMEOUT_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except _rclpy.RCLError:
        # Ctrl-C shut the context down while a callback was publishing: a clean exit too
        if rclpy.ok():
            raise
    except SettingsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:
        code = next((c for t, c in codes if isinstance(exc, t)), None)
        if code is None:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return code
    finally:
        faulthandler.dump_traceback_later(STUCK_EXIT_DUMP_S)   # dies with the process
        stuck = threading.Timer(STUCK_TEARDOWN_EXIT_S, _exit_after_stuck_teardown)
        stuck.daemon = True
        stuck.start()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        stuck.cancel()
    return 0


def message_class(msgtype: str) -> type:
    """The rclpy message class of a type name ``pkg/msg/Name`` (what the graph reports and
    bags store); ValueError when the package or message is not installed."""
    parts = msgtype.split("/")
    if len(parts) != 3 or parts[1] != "msg":
        raise ValueError(f"message type {msgtype!r} is not of the form pkg/msg/Name")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.msg"), parts[2])
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"message type {msgtype!r} is not installed: {exc}") from exc
