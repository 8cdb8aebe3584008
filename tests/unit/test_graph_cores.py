"""The ROS-free cores of latent_inference and mppi_planner: privileged latents (e_k, e₀ held and
re-read at an episode start), pairing order, and the planner's episode resets and warm-up."""

from __future__ import annotations

import numpy as np
import torch
from adnode_ros.control.latent_core import LatentCore
from adnode_ros.control.mppi import MPPISettings
from adnode_ros.control.planner_core import PlannerCore, StepMatcher
from adnode_ros.control.tasks import make_critic
from adnode_ros.dynamics import create_model

STEP_NS = 40_000_000
STATE = np.array([0.2, -0.1, 0.3, 0.0, 0.0, 0.0])
ACTION = np.array([0.3, -0.2])


def env_at(k: int) -> np.ndarray:
    """Made-up friction factors [6] that differ per step."""
    return np.array([2.0, 0.005, 0.0, 0.7, 0.04, 0.01]) + 0.01 * k


def encode(model, env: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return model.encode_env(torch.as_tensor(env, dtype=torch.float32)[None])[0].numpy()


def drive(core: LatentCore, stamps, env_first: bool = True):
    """Feed odometry, env factors and applied commands per stamp; the latents published."""
    out = []
    for k, stamp in enumerate(stamps):
        if env_first:
            out += core.add_env(stamp, env_at(k), 0.0)
        out += core.add_odometry(stamp, STATE + 0.01 * k, 0.0)
        if not env_first:
            out += core.add_env(stamp, env_at(k), 0.0)
        out += core.add_applied(stamp, ACTION, 0.0)
    return out


def test_phase1_latent_encodes_the_factors_of_its_own_stamp():
    torch.manual_seed(0)
    model = create_model("diffdrive", "adnode_p1")
    latents = drive(LatentCore(model), [k * STEP_NS for k in range(8)], env_first=False)
    assert [lat.stamp_ns for lat in latents] == [k * STEP_NS for k in range(8)]
    for k, lat in enumerate(latents):
        np.testing.assert_allclose(lat.z, encode(model, env_at(k)), atol=1e-6)
    # the history flag counts pairs for every kind, so every model takes M warm-up actions
    m = model.history_len
    assert [lat.history_complete for lat in latents] == [False] * m + [True] * (8 - m)


def test_fixed_node_holds_e0_and_rereads_it_at_an_episode_start():
    torch.manual_seed(0)
    model = create_model("diffdrive", "fixed_node")
    core = LatentCore(model)
    first = drive(core, [k * STEP_NS for k in range(4)])
    assert all(np.allclose(lat.z, encode(model, env_at(0)), atol=1e-6) for lat in first)
    start = 3 * STEP_NS + 4 * STEP_NS   # a gap > 3·dt: a new episode, e₀ read again
    core.add_env(start, env_at(9), 0.0)
    (lat,) = core.add_odometry(start, STATE, 0.0)
    np.testing.assert_allclose(lat.z, encode(model, env_at(9)), atol=1e-6)
    assert not lat.history_complete


def test_a_privileged_latent_waits_for_its_factors_then_times_out():
    model = create_model("diffdrive", "adnode_p1")
    core = LatentCore(model, pair_wait_s=0.5)
    assert core.add_odometry(0, STATE, now_s=10.0) == []   # no e_0 yet
    assert core.poll(10.2) == []
    # nothing to encode when no factors ever came: nothing is published (the planner's
    # watchdog then answers the step)
    assert core.poll(10.6) == [] and core.counts["no_env_factors"] == 1
    core.add_applied(0, ACTION, 10.7)
    (lat,) = core.add_env(STEP_NS, env_at(1), 11.0) + core.add_odometry(STEP_NS, STATE, 11.0)
    np.testing.assert_allclose(lat.z, encode(model, env_at(1)), atol=1e-6)


def test_planner_core_resets_warm_start_and_warmup_draws_at_an_episode_start():
    settings = MPPISettings.preset("diffdrive_goal", num_samples=32, horizon=4)
    model = create_model("diffdrive", "adnode_p2")
    core = PlannerCore(settings, model, make_critic(settings, "goal", (0.0, 0.0)),
                       warmup_seed=7)
    z = np.zeros(model.nz)
    first = [core.command(k * STEP_NS, STATE, z, False).action for k in range(3)]
    planned = core.command(3 * STEP_NS, STATE, z, True)
    assert planned.source == "plan" and planned.trajectory.shape == (5, 6)
    assert not torch.equal(core.mppi.mean, core.mppi.nominal.expand(4, -1))
    # the next episode (seed 7 + 1) draws other warm-up actions and starts from the nominal
    start = 3 * STEP_NS + 10 * STEP_NS
    second = core.command(start, STATE, z, False).action
    assert torch.equal(core.mppi.mean, core.mppi.nominal.expand(4, -1))
    assert core.episodes.episodes == 2 and not np.allclose(second, first[0])
    again = PlannerCore(settings, model, make_critic(settings, "goal", (0.0, 0.0)),
                        warmup_seed=7)
    np.testing.assert_array_equal(again.command(0, STATE, z, False).action, first[0])
    assert core.command(start + STEP_NS, STATE * np.nan, z, True).source == "safe"


def test_matcher_answers_a_stamp_once_and_drops_superseded_steps():
    matcher = StepMatcher(watchdog_s=2.0)
    assert matcher.odometry(0, STATE, 0.0) is None
    step = matcher.latent(0, np.zeros(8), True, 0.1)
    assert step is not None and step.stamp_ns == 0
    matcher.answer(0)
    assert matcher.latent(0, np.zeros(8), True, 0.2) is None and matcher.ignored == 1
    matcher.heard(STEP_NS, 1.0)
    matcher.odometry(2 * STEP_NS, STATE, 1.5)   # a newer step: the older one is dropped
    assert matcher.superseded == 1
    assert matcher.expired(3.0) is None
    missed = matcher.expired(3.6)
    assert missed.stamp_ns == 2 * STEP_NS and missed.missing == "latent"


def test_a_latent_missing_its_factors_is_retried_when_they_come_late():
    """Lock-step: the first pose reached texture_labeler late, so the fixed NODE had no e₀
    within pair_wait_s; the factors arriving later (or the bridge re-publishing the step)
    produce the latent then, instead of never (the planner waits for the first latent)."""
    model = create_model("diffdrive", "fixed_node")
    core = LatentCore(model, pair_wait_s=0.5)
    assert core.add_odometry(0, STATE, now_s=10.0) == []
    assert core.poll(10.6) == [] and core.counts["no_env_factors"] == 1
    (lat,) = core.add_env(0, env_at(0), 11.5)   # the label of the start, late
    assert lat.stamp_ns == 0
    np.testing.assert_allclose(lat.z, encode(model, env_at(0)), atol=1e-6)
    (again,) = core.add_odometry(0, STATE, 12.0)   # a re-publish now gets the stored latent
    assert again is lat
    # the same through a re-published step: the factors came while nothing was pending
    core = LatentCore(model, pair_wait_s=0.5)
    core.add_odometry(0, STATE, now_s=10.0)
    assert core.poll(10.6) == []
    core._failed_ns, failed = None, core._failed_ns   # as if the env came before the retry
    core.add_env(0, env_at(0), 11.0)
    core._failed_ns = failed
    (lat,) = core.add_odometry(0, STATE, 11.5)
    np.testing.assert_allclose(lat.z, encode(model, env_at(0)), atol=1e-6)
    # a failed stamp of an earlier episode is not retried in the next one
    core = LatentCore(model, pair_wait_s=0.5)
    core.add_odometry(0, STATE, now_s=10.0)
    assert core.poll(10.6) == []
    start = 10 * STEP_NS
    core.add_env(start, env_at(3), 11.0)
    (lat,) = core.add_odometry(start, STATE, 11.0)
    assert lat.stamp_ns == start and core.add_env(0, env_at(0), 11.2) == []
