"""The bench probe plays only once every pipeline node reports its inputs matched to a
publisher (``inputs_without_publisher`` in its /diagnostics summary): discovery is per pair of
participants, and a fresh clone's CI run had played the bag before the latent node's
/robot/odom matched the estimator (0 of 21 control frames planned, the live view's
subscriptions standing in for the planner's in a count)."""

from __future__ import annotations

from adnode_ros.node_support.runtime import (
    INPUTS_WITHOUT_PUBLISHER,
    diagnostic_array,
    inputs_matched,
    inputs_without_publisher,
    note_input_reports,
)
from adnode_ros.nodes.graph_bench_probe import (
    HOPS,
    PIPELINE_NODES,
    PIPELINE_TOPICS,
    GraphBenchProbe,
)
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, Image

TYPES = {**HOPS, "/camera/image_raw": Image, "/camera/camera_info": CameraInfo,
         "/robot/planned_path": Path, "/cmd_applied": TwistStamped}


def test_a_summary_lists_the_inputs_no_publisher_matches(ros):
    node = ros.add(Node("listener"))
    for topic in ("/robot/pose", "/robot/odom"):
        node.create_subscription(TYPES[topic], topic, lambda _m: None, 10)
    assert inputs_without_publisher(node) == "/robot/odom,/robot/pose"
    ros.add(Node("talker")).create_publisher(TYPES["/robot/pose"], "/robot/pose", 10)
    assert ros.spin_until(lambda: inputs_without_publisher(node) == "/robot/odom")
    values = {kv.key: kv.value for kv in diagnostic_array(
        node, DiagnosticStatus.OK, "ok", {"a": 1}, summary=True).status[0].values}
    assert values == {"a": "1", INPUTS_WITHOUT_PUBLISHER: "/robot/odom"}
    per_step = diagnostic_array(node, DiagnosticStatus.OK, "ok", {"a": 1}).status[0].values
    assert [kv.key for kv in per_step] == ["a"]


def test_one_reading_of_a_reported_input_list():
    published = {"/robot/odom"}.__contains__
    assert not inputs_matched(None, published)   # no summary heard yet
    assert inputs_matched("", published)
    assert not inputs_matched("/goal_pose,/robot/odom", published)
    assert inputs_matched("/goal_pose,/sim/env_factors", published)   # nobody publishes them


def test_each_nodes_latest_summary_is_its_report():
    def status(name: str, **values: str) -> DiagnosticStatus:
        return DiagnosticStatus(name=name, values=[KeyValue(key=k, value=v)
                                                   for k, v in values.items()])

    reports: dict[str, str] = {}
    note_input_reports(DiagnosticArray(status=[
        status("latent_inference", inputs_without_publisher="/robot/odom"),
        status("mppi_planner", inputs_without_publisher="")]), reports)
    assert reports == {"latent_inference": "/robot/odom", "mppi_planner": ""}
    # a per-step status (no key) keeps the last report; a later summary replaces it
    note_input_reports(DiagnosticArray(status=[status("latent_inference", swaps="1")]), reports)
    assert reports["latent_inference"] == "/robot/odom"
    note_input_reports(DiagnosticArray(status=[
        status("latent_inference", inputs_without_publisher=""),
        status("mppi_planner", inputs_without_publisher="/goal_pose")]), reports,
        names=("latent_inference",))
    assert reports == {"latent_inference": "", "mppi_planner": ""}   # only the named node


def test_the_probe_waits_for_each_pipeline_node_to_report_its_inputs_matched(ros, tmp_path):
    probe = ros.add(GraphBenchProbe(parameter_overrides=[
        Parameter("bag", value=str(tmp_path / "b")), Parameter("output", value="o.json")]))
    others = ros.add(Node("pipeline_stand_in"))
    for topic in PIPELINE_TOPICS:
        others.create_publisher(TYPES[topic], topic, 10)
    # a viewer subscribing to every input: more subscriptions than the pipeline has
    viewer = ros.add(Node("live_view"))
    for topic, msgtype in TYPES.items():
        viewer.create_subscription(msgtype, topic, lambda _m: None, 1)
    diagnostics = others.create_publisher(DiagnosticArray, "/diagnostics", 10)

    def report(node: str, unmatched: str) -> None:
        diagnostics.publish(DiagnosticArray(status=[DiagnosticStatus(name=node, values=[
            KeyValue(key=INPUTS_WITHOUT_PUBLISHER, value=unmatched)])]))

    assert ros.spin_until(lambda: diagnostics.get_subscription_count() > 0)
    ros.spin_for(0.5)
    assert not probe._pipeline_up()
    # every node reports, the latent node with /robot/odom not matched yet
    for node in PIPELINE_NODES:
        report(node, "/goal_pose,/robot/odom" if node == "latent_inference" else "/goal_pose")
    ros.spin_for(0.5)
    assert not probe._pipeline_up()
    report("latent_inference", "/goal_pose,/sim/env_factors")
    assert ros.spin_until(probe._pipeline_up, timeout=10.0)
