"""The bench probe plays only once the pipeline's own nodes subscribe: the live view
(``adnode bench graph --view``) subscribes to the same topics, and a count of subscriptions
let the bag play before the planner had subscribed (a fresh clone's CI run: 0 of 21 control
frames got a path)."""

from __future__ import annotations

from adnode_ros.nodes.graph_bench_probe import (
    HOPS,
    PIPELINE_INPUTS,
    PIPELINE_TOPICS,
    GraphBenchProbe,
)
from nav_msgs.msg import Path
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image

TYPES = {**HOPS, "/camera/image_raw": Image, "/robot/planned_path": Path}


def subscriber(name: str, topics) -> Node:
    node = Node(name)
    for topic in topics:
        node.create_subscription(TYPES[topic], topic, lambda _m: None, 1)
    return node


def test_the_live_views_subscriptions_do_not_stand_in_for_the_pipelines(ros, tmp_path):
    probe = ros.add(GraphBenchProbe(parameter_overrides=[
        Parameter("bag", value=str(tmp_path / "b")), Parameter("output", value="o.json")]))
    publishers = ros.add(Node("publishers"))
    for topic in PIPELINE_TOPICS:
        publishers.create_publisher(TYPES[topic], topic, 1)
    # the view and a second copy of it: more subscriptions on every input than the pipeline has
    ros.add(subscriber("live_view", PIPELINE_INPUTS))
    ros.add(subscriber("another_viewer", PIPELINE_INPUTS))
    ros.spin_for(1.0)
    assert not probe._pipeline_up()
    for node in sorted(set().union(*PIPELINE_INPUTS.values())):
        ros.add(subscriber(node, [t for t, nodes in PIPELINE_INPUTS.items() if node in nodes]))
    assert ros.spin_until(probe._pipeline_up, timeout=10.0)
