"""Batched episodes (eval/batch.py) against serial ones: in float64 every episode of a batch
follows its serial run to 1e-6 m over the first 20 steps, for each latent source (history, e_k,
e₀), each critic (goal, path, quadrotor) and with slots refilled as episodes finish."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from adnode_ros.control.latent_core import LatentBatch
from adnode_ros.control.mppi import DynamicsMotionModel, GoalCritic, MPPISettings, PathCritic
from adnode_ros.control.mppi.critics import stack_critics
from adnode_ros.control.paths import stadium_path
from adnode_ros.control.planner_core import SOURCE_PLAN, SOURCE_SAFE, PlannerCore, plan_steps
from adnode_ros.dynamics import load_model
from adnode_ros.eval.batch import BatchRunner
from adnode_ros.eval.episode import EpisodeRunner
from adnode_ros.eval.scenario import load_scenario, scenario_dir

REPO = Path(__file__).resolve().parents[2]
STEPS = 20
TOLERANCE_M = 1e-6
SEEDS = (0, 1, 2)


def _pair(scenario_file: str, kind: str, samples: int, limit: int, batch: int):
    sc = load_scenario(scenario_dir() / scenario_file)
    model = load_model(REPO / "models" / sc.robot / kind, robot=sc.robot).double()
    settings = replace(sc.settings, num_samples=samples, dtype="float64")
    serial = {s: EpisodeRunner(sc, model, settings, step_limit=limit).run(s, record=True)
              for s in SEEDS}
    batched = {r.seed: r for r in BatchRunner(sc, model, batch, settings, step_limit=limit)
               .run(SEEDS, record=SEEDS)}
    return sc, serial, batched


@pytest.mark.parametrize(("scenario_file", "kind", "samples", "limit"), [
    ("table1_goal_radial.yaml", "adnode_p2", 64, STEPS),   # history latent, goal critic
    ("table1_goal_radial.yaml", "adnode_p1", 64, STEPS),   # e_k
    ("table2_goal_tv5.yaml", "fixed_node", 64, STEPS),     # e₀, held per episode
    ("table1_path_radial.yaml", "adnode_p2", 64, STEPS),   # path critic (per-episode refs)
    ("table3_hover_sinusoidal.yaml", "adnode_p2", 32, 16),  # quadrotor critic
])
def test_batched_episodes_follow_the_serial_ones_in_float64(scenario_file, kind, samples,
                                                            limit):
    torch.set_num_threads(1)
    sc, serial, batched = _pair(scenario_file, kind, samples, limit, batch=2)  # 3 seeds: refill
    assert sorted(batched) == list(SEEDS)
    for seed in SEEDS:
        a, b = serial[seed], batched[seed]
        assert a.steps == b.steps > sc.warmup_steps   # planned steps are compared
        k = min(a.steps, STEPS) + 1
        gap = np.abs(a.states[:k, :3] - b.states[:k, :3]).max()
        assert gap < TOLERANCE_M, (seed, gap)


def test_batch_of_one_is_the_serial_runner():
    sc = load_scenario(scenario_dir() / "table1_goal_radial.yaml")
    model = load_model(REPO / "models/diffdrive/adnode_p2", robot="diffdrive")
    settings = replace(sc.settings, num_samples=32)
    serial = [EpisodeRunner(sc, model, settings, step_limit=12).run(s).record() for s in SEEDS]
    batched = [r.record() for r in BatchRunner(sc, model, 1, settings, step_limit=12)
               .run(SEEDS)]
    for a, b in zip(serial, batched, strict=True):
        a.pop("wall_s"), b.pop("wall_s")
        assert a == b


def test_batch_rejects_what_it_cannot_batch():
    sc = load_scenario(scenario_dir() / "table1_goal_radial.yaml")
    model = load_model(REPO / "models/diffdrive/adnode_p2", robot="diffdrive")
    with pytest.raises(ValueError, match="batch must be >= 1"):
        BatchRunner(sc, model, 0)
    with pytest.raises(ValueError, match="only a learned model"):
        BatchRunner(sc, object(), 2)
    settings = MPPISettings.preset("diffdrive_goal")
    mixed = [GoalCritic.from_settings(settings, (0.0, 0.0)),
             PathCritic.from_settings(settings, stadium_path())]
    with pytest.raises(ValueError, match="of one class"):
        stack_critics(mixed)


def test_latent_batch_fills_every_deferred_latent_in_one_call():
    model = load_model(REPO / "models/diffdrive/adnode_p2", robot="diffdrive")
    rng = np.random.default_rng(0)
    inputs = [rng.normal(size=(model.history_len, 8)) for _ in range(3)]
    batch = LatentBatch(model)
    outs = [batch.defer(x) for x in inputs]
    assert all(not o.any() for o in outs)
    assert batch.run() == 3 and batch.run() == 0
    for x, out in zip(inputs, outs, strict=True):
        with torch.no_grad():
            alone = model.latent_of(torch.as_tensor(x, dtype=torch.float32)[None])[0]
        np.testing.assert_allclose(out, alone.double().numpy(), atol=1e-5)


def test_a_bad_latent_in_a_batch_gets_the_safe_command_and_the_others_plan():
    model = load_model(REPO / "models/diffdrive/adnode_p2", robot="diffdrive")
    settings = replace(MPPISettings.preset("diffdrive_goal"), num_samples=16)
    motion = DynamicsMotionModel(model)
    cores = [PlannerCore(settings, None, GoalCritic.from_settings(settings, (0.0, 0.0)),
                         motion=motion) for _ in range(3)]
    state = np.array([0.5, 0.2, 3.0, 0.0, 0.0, 0.0])
    zs = [np.zeros(model.nz), np.zeros(model.nz + 1), np.zeros(model.nz)]   # one too long
    steps = [c.prepare(0, state, z, history_complete=True) for c, z in zip(cores, zs)]
    commands = plan_steps(cores, steps)
    assert [c.source for c in commands] == [SOURCE_PLAN, SOURCE_SAFE, SOURCE_PLAN]
    assert "planning failed" in commands[1].reason
