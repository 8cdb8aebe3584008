"""In-process rclpy tests of latent_inference with real messages: the history flag after M
pairs and z̃ = encode_history of exactly those pairs, repeated stamps, episode gaps, and online
learning form (b): every odometry message gets its latent while the factor estimate adapts, and
on a recorded quadrotor bag without /sim/env_factors the estimate moves to the bag's wind with
every latent on g's image."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import torch
from adnode_ros.collect.simulated import QuadrotorPolicy, collect
from adnode_ros.data.bag_io import BagReader
from adnode_ros.data.messages import (
    CMD_APPLIED_TOPIC,
    ENV_TOPIC,
    GROUND_TRUTH_TOPIC,
    joint_fields_to_latent,
    odometry_to_state,
    twist_to_action,
)
from adnode_ros.dynamics import load_model
from adnode_ros.dynamics.checkpoint import read_config
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.nodes.latent_inference import LatentInference
from adnode_ros.robots import get_robot
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

SPEC = get_robot("diffdrive")
STEP_NS = 40_000_000
#: Online learning on the untrained diff-drive checkpoint (which records no training factors,
#: so the range is given): the two sliding frictions estimated, the other factors held.
ONLINE = {"online_learning.enabled": True,
          "online_learning.low": [0.2, 0.0, 0.0, 0.2, 0.0, 0.0],
          "online_learning.high": [2.0, 0.0, 0.0, 2.0, 0.0, 0.0]}
#: Odometry steps of the diff-drive online test (samples: all but the first M + 1).
ONLINE_STEPS = 40
QUADROTOR_MODEL = Path(__file__).resolve().parents[2] / "models" / "quadrotor" / "adnode_p2"
#: The bag's wind (inside the training range |d_x| <= 1 N) and form (b)'s range on it.
BAG_WIND_X = 0.9
QUADROTOR_ONLINE = {"online_learning.enabled": True, "online_learning.low": [-5.0, 0.0, 0.0],
                    "online_learning.high": [5.0, 0.0, 0.0]}
#: The probe's topics: it records the latents, publishes odometry and applied commands.
LATENT, ODOM, APPLIED = "/robot/latent", "/robot/odom", "/cmd_applied"


def latent_probe(ros):
    """The test node: publishes odometry and applied commands; records the latents."""
    return ros.probe("latent_probe", listen={LATENT: JointState},
                     publish={ODOM: Odometry, APPLIED: TwistStamped})


def stamps(probe) -> list[int]:
    return [conv.stamp_ns(m.header.stamp) for m in probe.got[LATENT]]


@pytest.fixture()
def make_graph(ros, model_dir):
    def make(**params):
        overrides = [Parameter(k, value=v) for k, v in
                     {"model_path": str(model_dir), **params}.items()]
        node = ros.add(LatentInference(parameter_overrides=overrides))
        probe = latent_probe(ros)
        assert ros.spin_until(probe.linked)   # both publishers matched, /robot/latent published
        return node, probe

    return make


def state_at(k: int) -> np.ndarray:
    """A smooth made-up trajectory [6] (the node does not care about physics)."""
    t = 0.04 * k
    return np.array([0.3 * t, 0.1 * np.sin(t), 0.2 * t, 0.3, 0.1 * np.cos(t), 0.2])


def action_at(k: int) -> np.ndarray:
    return np.array([0.5 * np.cos(0.3 * k), 0.4 * np.sin(0.2 * k)])


def step(ros, probe, stamp: int, k: int) -> JointState:
    """Publish odometry k, wait for its latent, then publish the action applied in it."""
    latents = probe.got[LATENT]
    n = len(latents)
    probe.send(ODOM, conv.odometry(SPEC, state_at(k), stamp))
    assert ros.spin_until(lambda: len(latents) > n), f"no latent for stamp {stamp}"
    probe.send(APPLIED, conv.twist_stamped(SPEC, action_at(k), stamp))
    return latents[-1]


def test_history_flag_repeated_stamps_and_episode_gap(make_graph, ros, model_dir):
    node, probe = make_graph()
    latents_got = probe.got[LATENT]
    m = node.model.history_len
    flags, latents = [], []
    for k in range(m + 3):
        msg = step(ros, probe, k * STEP_NS, k)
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
    n = len(latents_got)
    probe.send(ODOM, conv.odometry(SPEC, state_at(0), (m + 1) * STEP_NS))
    assert ros.spin_until(lambda: len(latents_got) == n + 1)
    assert list(latents_got[-1].position) == list(latents_got[m + 1].position)
    assert node.core.counts["republished"] == 1
    # a gap > 3·dt starts an episode: the history is incomplete again
    start = (m + 2) * STEP_NS + 4 * STEP_NS
    msg = step(ros, probe, start, 0)
    assert joint_fields_to_latent(msg.name, msg.position)[1] is False
    assert node.core.episodes.episodes == 2


def test_a_lost_applied_command_delays_the_latent_by_at_most_pair_wait(make_graph, ros):
    wait_s = 0.3
    node, probe = make_graph(pair_wait_s=wait_s)
    latents = probe.got[LATENT]
    probe.send(ODOM, conv.odometry(SPEC, state_at(0), 0))
    assert ros.spin_until(lambda: latents)
    # the applied command of step 0 never comes: the latent of step 1 waits, then goes out
    probe.clear(LATENT)
    probe.send(ODOM, conv.odometry(SPEC, state_at(1), STEP_NS))
    sent = time.monotonic()
    assert ros.spin_until(lambda: latents, timeout=5.0)
    assert time.monotonic() - sent >= 0.8 * wait_s
    assert stamps(probe) == [STEP_NS] and node.core.counts["pair_timed_out"] == 1


def test_online_learning_adapts_while_answering_every_odometry(make_graph, ros, tmp_path):
    out = tmp_path / "adapted"
    node, probe = make_graph(**ONLINE, **{"online_learning.output_path": str(out)})
    weights = {n: p.detach().clone() for n, p in node.model.named_parameters()}
    first = node.worker.estimate
    sent = []
    for k in range(ONLINE_STEPS):   # the worker runs behind; every step still gets its latent
        sent.append(k * STEP_NS)
        step(ros, probe, k * STEP_NS, k)
    k = ONLINE_STEPS
    assert ros.spin_until(lambda: node.worker.samples == node.worker.submitted,
                          timeout=120.0)   # generous: 2 shared cores in CI
    assert node.worker.samples >= 20 and not node.worker.error, \
        (node.worker.samples, node.worker.submitted, node.worker.error)
    # one latent per odometry message, in order, none missing or doubled
    assert stamps(probe) == sent
    # a transition (x_j, u_j, x_j+1) for every pair j >= M whose next state came
    assert node.worker.submitted == k - 1 - node.model.history_len
    # form (b) moves the estimate only: no weight of the model changes
    assert all(torch.equal(weights[n], p) for n, p in node.model.named_parameters())
    assert np.all(node.worker.estimate[[1, 2, 4, 5]] == 0.0)   # the held factors
    worker = node.worker
    node.destroy_node()   # saves the adapted estimate as the checkpoint's prior
    saved = read_config(out)["training"]["online_learning"]
    assert saved["form"] == "b" and saved["samples"] == worker.submitted
    np.testing.assert_allclose(saved["estimator"]["prior_mean"], worker.estimate)
    assert saved["updates"] == 0 or not np.array_equal(worker.estimate, first)
    load_model(out, robot="diffdrive")


def quadrotor_bag(path: Path) -> Path:
    """Three random-action runs in a constant BAG_WIND_X wind, written as a rosbag2 bag."""
    policy = QuadrotorPolicy(wind_x_range=(BAG_WIND_X, BAG_WIND_X)).make(get_robot("quadrotor"))
    return collect("quadrotor", path, 3, seed=0, policy=policy, progress=False)


def test_online_learning_adapts_from_a_bag_without_privileged_topics(ros, tmp_path):
    """The bag's ground truth is replayed as /robot/odom with its /cmd_applied; its
    /sim/env_factors is not sent and the node does not subscribe to it. The estimate moves from
    the prior 0 N towards the bag's 0.9 N, every latent lies on g's image (near g of a fine grid
    of d_x, where h's latents do not), and the saved checkpoint starts the next node there."""
    spec = get_robot("quadrotor")
    bag = quadrotor_bag(tmp_path / "bag")
    with BagReader(bag) as reader:
        assert ENV_TOPIC in reader.topics   # recorded, deliberately not replayed
        odom = [(t, odometry_to_state(spec, m))
                for _, t, m in reader.messages([GROUND_TRUTH_TOPIC])]
        applied = {t: twist_to_action(spec, m.twist)
                   for _, t, m in reader.messages([CMD_APPLIED_TOPIC])}
    out = tmp_path / "adapted"
    overrides = [Parameter(k, value=v) for k, v in {
        "model_path": str(QUADROTOR_MODEL), "robot": "quadrotor",
        "online_learning.output_path": str(out), **QUADROTOR_ONLINE}.items()]
    node = ros.add(LatentInference(parameter_overrides=overrides))
    probe = latent_probe(ros)
    got = probe.got[LATENT]
    assert ros.spin_until(lambda: probe.linked(ODOM, APPLIED))
    assert not node.get_subscriptions_info_by_topic(ENV_TOPIC)
    for stamp, state in odom:
        n = len(got)
        probe.send(ODOM, conv.odometry(spec, state, stamp))
        assert ros.spin_until(lambda: len(got) > n), f"no latent for {stamp}"
        if stamp in applied:
            probe.send(APPLIED, conv.twist_stamped(spec, applied[stamp], stamp))
    assert ros.spin_until(lambda: node.worker.samples == node.worker.submitted,
                          timeout=60.0), (node.worker.samples, node.worker.submitted)
    estimate = node.worker.estimate
    assert node.worker.submitted >= 100 and not node.worker.error
    assert estimate[0] > 0.5 * BAG_WIND_X, estimate
    latents = np.array([joint_fields_to_latent(m.name, m.position)[0] for m in got])
    with torch.no_grad():
        grid = torch.linspace(-5.0, 5.0, 20001, dtype=torch.float32)
        image = node.model.encode_env(torch.stack([grid, 0 * grid, 0 * grid], dim=1))
        exact = "donot_use_mm_for_euclid_dist"   # the matmul form loses ~1e-3 here
        distance = torch.cdist(torch.as_tensor(latents, dtype=torch.float32), image,
                               compute_mode=exact)
        nearest = distance.min(dim=1).values
        history = torch.as_tensor(np.stack([np.concatenate([s, applied[t]])
                                            for t, s in odom[:10]]), dtype=torch.float32)
        h = node.model.encode_history(history[None])
        h_distance = torch.cdist(h, image, compute_mode=exact).min()
    assert float(nearest.max()) < 1e-3 < float(h_distance), (nearest.max(), h_distance)
    node.destroy_node()
    ros.executor.shutdown()
    probe.destroy_node()
    saved = read_config(out)["training"]["online_learning"]["estimator"]
    assert saved["prior_mean"][0] == pytest.approx(float(estimate[0]), abs=0.3)
    again = LatentInference(parameter_overrides=[
        Parameter("model_path", value=str(out)), Parameter("robot", value="quadrotor"),
        *[Parameter(k, value=v) for k, v in QUADROTOR_ONLINE.items()]])
    assert again.worker.estimate[0] == pytest.approx(saved["prior_mean"][0])
    again.destroy_node()
