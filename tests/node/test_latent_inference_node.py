"""In-process rclpy tests of latent_inference with real messages: the history flag after M
pairs and z̃ = encode_history of exactly those pairs, repeated stamps, episode gaps, and online
learning form (b) changing the adaptive module while every odometry message gets its latent."""

from __future__ import annotations

import time

import numpy as np
import pytest
import rclpy
import torch
from adnode_ros.data.messages import joint_fields_to_latent
from adnode_ros.dynamics import create_model, load_model, save_model
from adnode_ros.nodes import conversions as conv
from adnode_ros.nodes.common import LOCKSTEP_QOS
from adnode_ros.nodes.latent_inference import LatentInference
from adnode_ros.robots import get_robot
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from ros_spin import spin_until
from sensor_msgs.msg import JointState

SPEC = get_robot("diffdrive")
STEP_NS = 40_000_000
#: Online learning small enough to update within a few steps of the test.
ONLINE = {"online_learning.enabled": True, "online_learning.batch_size": 8,
          "online_learning.period_steps": 4, "online_learning.steps_per_update": 3,
          "online_learning.lr": 1e-2}


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    """An untrained AD-NODE Phase 2 checkpoint (history latent, M = 5)."""
    path = tmp_path_factory.mktemp("model") / "adnode_p2"
    torch.manual_seed(1)
    save_model(create_model("diffdrive", "adnode_p2"), path)
    return path


class Probe:
    """Publishes odometry and applied commands; records the latents."""

    def __init__(self, node) -> None:
        self.node = node
        self.latents: list[JointState] = []
        node.create_subscription(JointState, "/robot/latent", self.latents.append, LOCKSTEP_QOS)
        self.pub_odom = node.create_publisher(Odometry, "/robot/odom", LOCKSTEP_QOS)
        self.pub_applied = node.create_publisher(TwistStamped, "/cmd_applied", LOCKSTEP_QOS)

    def stamps(self) -> list[int]:
        return [conv.stamp_ns(m.header.stamp) for m in self.latents]


@pytest.fixture()
def make_graph(model_dir):
    made = []

    def make(**params):
        rclpy.init()
        overrides = [Parameter(k, value=v) for k, v in
                     {"model_path": str(model_dir), **params}.items()]
        node = LatentInference(parameter_overrides=overrides)
        probe = Probe(rclpy.create_node("latent_probe"))
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        ex.add_node(probe.node)
        made.append((ex, node, probe))
        assert spin_until(ex, lambda: probe.pub_odom.get_subscription_count() > 0
                          and probe.pub_applied.get_subscription_count() > 0
                          and len(probe.node.get_publishers_info_by_topic("/robot/latent")) > 0)
        return node, probe, ex

    yield make
    for ex, node, probe in made:
        ex.shutdown()
        if node.handle is not None:
            node.destroy_node()
        probe.node.destroy_node()
    rclpy.try_shutdown()


def state_at(k: int) -> np.ndarray:
    """A smooth made-up trajectory [6] (the node does not care about physics)."""
    t = 0.04 * k
    return np.array([0.3 * t, 0.1 * np.sin(t), 0.2 * t, 0.3, 0.1 * np.cos(t), 0.2])


def action_at(k: int) -> np.ndarray:
    return np.array([0.5 * np.cos(0.3 * k), 0.4 * np.sin(0.2 * k)])


def step(probe, ex, stamp: int, k: int) -> JointState:
    """Publish odometry k, wait for its latent, then publish the action applied in it."""
    n = len(probe.latents)
    probe.pub_odom.publish(conv.odometry(SPEC, state_at(k), stamp))
    assert spin_until(ex, lambda: len(probe.latents) > n), f"no latent for stamp {stamp}"
    probe.pub_applied.publish(conv.twist_stamped(SPEC, action_at(k), stamp))
    return probe.latents[-1]


def test_history_flag_repeated_stamps_and_episode_gap(make_graph, model_dir):
    node, probe, ex = make_graph()
    m = node.model.history_len
    flags, latents = [], []
    for k in range(m + 3):
        msg = step(probe, ex, k * STEP_NS, k)
        assert conv.stamp_ns(msg.header.stamp) == k * STEP_NS
        z, complete = joint_fields_to_latent(msg.name, msg.position, nz=8)
        flags.append(complete)
        latents.append(z)
    assert flags == [False] * m + [True] * 3
    # z̃ at step M+2 = h(pairs M+2−M … M+1), computed here from the same checkpoint
    k = m + 2
    history = np.stack([np.concatenate([state_at(i), action_at(i)]) for i in range(k - m, k)])
    with torch.no_grad():
        expected = load_model(model_dir).encode_history(
            torch.as_tensor(history, dtype=torch.float32)[None])[0].numpy()
    np.testing.assert_allclose(latents[k], expected, rtol=1e-5, atol=1e-6)
    # a repeated stamp re-publishes the stored latent, nothing new is computed
    n = len(probe.latents)
    probe.pub_odom.publish(conv.odometry(SPEC, state_at(0), (m + 1) * STEP_NS))
    assert spin_until(ex, lambda: len(probe.latents) == n + 1)
    assert list(probe.latents[-1].position) == list(probe.latents[m + 1].position)
    assert node.core.counts["republished"] == 1
    # a gap > 3·dt starts an episode: the history is incomplete again
    start = (m + 2) * STEP_NS + 4 * STEP_NS
    msg = step(probe, ex, start, 0)
    assert joint_fields_to_latent(msg.name, msg.position)[1] is False
    assert node.core.episodes.episodes == 2


def test_a_lost_applied_command_delays_the_latent_by_at_most_pair_wait(make_graph):
    wait_s = 0.3
    node, probe, ex = make_graph(pair_wait_s=wait_s)
    probe.pub_odom.publish(conv.odometry(SPEC, state_at(0), 0))
    assert spin_until(ex, lambda: probe.latents)
    # the applied command of step 0 never comes: the latent of step 1 waits, then goes out
    probe.latents.clear()
    probe.pub_odom.publish(conv.odometry(SPEC, state_at(1), STEP_NS))
    sent = time.monotonic()
    assert spin_until(ex, lambda: probe.latents, timeout=5.0)
    assert time.monotonic() - sent >= 0.8 * wait_s
    assert probe.stamps() == [STEP_NS] and node.core.counts["pair_timed_out"] == 1


def test_online_learning_adapts_while_answering_every_odometry(make_graph, tmp_path):
    out = tmp_path / "adapted"
    node, probe, ex = make_graph(**ONLINE, **{"online_learning.output_path": str(out)})
    before = {n: p.detach().clone() for n, p in node.model.adaptive_module.named_parameters()}
    state_net = {n: p.detach().clone() for n, p in node.model.state_net.named_parameters()}
    sent = []
    k = 0
    deadline = time.monotonic() + 120.0  # generous: 2 shared cores in CI
    while (node.swaps < 2 or k < 30) and time.monotonic() < deadline:
        sent.append(k * STEP_NS)
        step(probe, ex, k * STEP_NS, k)
        k += 1
    assert node.worker.updates >= 2 and node.swaps >= 2, \
        (node.worker.updates, node.swaps, node.worker.samples, node.worker.error)
    # one latent per odometry message, in order, none missing or doubled
    assert probe.stamps() == sent
    after = dict(node.model.adaptive_module.named_parameters())
    assert any(not torch.equal(before[n], after[n]) for n in before)
    # a sample (M pairs, x_j, u_j, x_j+1) for every pair j >= M whose next state came
    assert node.worker.submitted == k - 1 - node.model.history_len
    # shutdown saves the adapted module as a checkpoint that loads
    node.destroy_node()
    saved = load_model(out, robot="diffdrive")
    assert any(not torch.equal(before[n], p) for n, p in
               saved.adaptive_module.named_parameters())
    # form (b) here adapts the adaptive module only: the state net is the offline one
    assert all(torch.equal(state_net[n], p) for n, p in saved.state_net.named_parameters())
