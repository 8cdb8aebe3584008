"""When a lock-step bridge may publish its first state (sim_bridge's ``wait_for_recorder`` and
``wait_for_subscribers``): a lock-step state is published once, so whoever must see every step
has to be matched before the first.

* the recorder: bag_recorder's /bag_recorder/ready (std_msgs/String, transient local) names the
  recorded topics, and each of the bridge's publishers of those topics has matched every
  subscription the graph shows (the bag then holds every topic from its first message);
* named nodes (the latent node, whose history needs step 0's pair; a goal_monitor deciding the
  run): each has a subscription of one of the bridge's topics and the bridge's publisher has
  matched every subscription of that topic (over a network discovery can take seconds); a
  named node that publishes /diagnostics has also reported its own inputs matched (its
  summary's ``inputs_without_publisher`` names no topic the graph shows a publisher of): the
  latent node's /robot/odom comes from the estimator, not the bridge, and discovery is per pair
  of participants (a loaded machine once lost steps 0-2's odometry to the latent node: its
  history was complete at step 8).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from adnode_ros.data.record_replay import RECORDER_READY_TOPIC
from adnode_ros.node_support.runtime import LOCKSTEP_QOS, inputs_matched, note_input_reports

#: Where the named nodes' summaries come.
DIAGNOSTICS = "/diagnostics"

#: The recorder's announcement: the last one reaches a bridge that starts later.
READY_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)


class StartGate:
    """Whether ``node``'s ``publishers()`` may publish the first state (module docstring)."""

    def __init__(self, node: Node, publishers: Callable[[], Sequence[Publisher]],
                 wait_for_recorder: bool, subscribers: Sequence[str]) -> None:
        self.node = node
        self.publishers = publishers
        self.wait_for_recorder = wait_for_recorder
        self.subscribers = tuple(subscribers)
        self.recorded: set[str] | None = None
        #: Each node's latest ``inputs_without_publisher`` (its /diagnostics summary).
        self.unmatched_inputs: dict[str, str] = {}
        if wait_for_recorder:
            node.create_subscription(String, RECORDER_READY_TOPIC, self._on_ready, READY_QOS)
        self._diagnostics = node.create_subscription(
            DiagnosticArray, DIAGNOSTICS, self._on_diagnostics, LOCKSTEP_QOS) \
            if self.subscribers else None

    @property
    def needed(self) -> bool:
        """Whether there is anything to wait for."""
        return self.wait_for_recorder or bool(self.subscribers)

    def names(self) -> list[str]:
        """Who the gate waits for, for the logs."""
        return (["recorder"] if self.wait_for_recorder else []) + list(self.subscribers)

    def _on_ready(self, msg: String) -> None:
        self.recorded = set(msg.data.split())

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        note_input_reports(msg, self.unmatched_inputs, self.subscribers)

    def _inputs_unmatched(self, name: str) -> bool:
        """Whether ``name`` publishes /diagnostics and has not reported its inputs matched: no
        summary yet, or one naming an input the graph shows a publisher of (an input nobody
        publishes, e.g. the planner's /goal_pose, does not hold the gate)."""
        if not any(i.node_name == name
                   for i in self.node.get_publishers_info_by_topic(DIAGNOSTICS)):
            return False
        return not inputs_matched(self.unmatched_inputs.get(name),
                                  lambda topic: self.node.count_publishers(topic) > 0)

    def _unmatched(self, pub: Publisher) -> bool:
        shown = len(self.node.get_subscriptions_info_by_topic(pub.topic_name))
        return pub.get_subscription_count() < max(1, shown)

    def unmatched_recorded_topics(self) -> list[str] | None:
        """The recorded topics whose publisher has not matched every subscription the graph
        shows (None: no announcement from the recorder yet; [] without ``wait_for_recorder``)."""
        if not self.wait_for_recorder:
            return []
        if self.recorded is None:
            return None
        return [p.topic_name for p in self.publishers()
                if p.topic_name in self.recorded and self._unmatched(p)]

    def unmatched_subscribers(self) -> list[str]:
        """The named nodes not yet seen subscribing to one of the topics, or not all matched."""
        waiting = []
        for name in self.subscribers:
            theirs = [p for p in self.publishers()
                      if any(i.node_name == name
                             for i in self.node.get_subscriptions_info_by_topic(p.topic_name))]
            if not theirs or any(self._unmatched(p) for p in theirs) \
                    or self._inputs_unmatched(name):
                waiting.append(name)
        return waiting

    def open(self) -> bool:
        """Whether the first state may go out now (then the gate stops listening)."""
        is_open = self.unmatched_recorded_topics() == [] and not self.unmatched_subscribers()
        if is_open and self._diagnostics is not None:
            self.node.destroy_subscription(self._diagnostics)
            self._diagnostics = None
        return is_open

    def waiting_for(self) -> str:
        """What the gate still waits for, in words."""
        missing = self.unmatched_recorded_topics()
        what = [f"bag_recorder's announcement on {RECORDER_READY_TOPIC}"] if missing is None \
            else [f"its subscriptions of {', '.join(missing)} to match"] if missing else []
        what += [f"{name} to subscribe and match (and report its inputs matched)"
                 for name in self.unmatched_subscribers()]
        return "; ".join(what)
