"""The evaluation loop is unchanged: a few episodes (every latent source, the goal, path and
quadrotor critics, both diff-drive fields) follow committed reference trajectories.

How this stays true on every x86-64 CPU (docs/architecture.md, "Reproducible, and honest about
how"): float32 kernels differ in the last bits between CPUs and the closed loop amplifies that
into other step counts, so no test compares with float32 numbers made elsewhere. Here the
episodes run in float64 (model and MPPI) and the comparison is a tolerance on the first
``STEPS`` steps: measured on one AMD EPYC between torch's native kernels, its generic ones
(``ATEN_CPU_CAPABILITY=default``) and MKL's compatible path (``MKL_CBWR=COMPATIBLE``), states
and actions stay within 2e-9 of each other over these 50 steps (they part only near the goal,
past step 70, where the goal-reaching cost is flat), while a change of one state-net weight by
1e-4 moves them by 2e-3 to 2 (the perturbation tests below): a loop change cannot hide under
``TOLERANCE``, a CPU's last bits cannot reach it. Bit-equality is claimed only on
the machine at hand: a float32 episode repeats bit for bit in one process.

The reference is written by ``python tests/unit/test_eval_records_unchanged.py --write`` (only
after an intended behaviour change; say so in the commit)."""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from adnode_ros.dynamics import load_model
from adnode_ros.eval.episode import EpisodeRunner
from adnode_ros.eval.scenario import load_scenario, scenario_dir

REPO = Path(__file__).resolve().parents[2]
REFERENCE = REPO / "tests" / "data" / "episode_references_float64.json"
#: Steps compared (warm-up included): the goal episodes end from step ~80 on.
STEPS = 50
#: Largest state / action difference accepted (state and action units). Cross-kernel
#: differences measured: ≤ 2e-9 over these steps.
TOLERANCE = 1e-6
#: (scenario file, model kind, seed): history latent (P2), e_k (P1), e₀ (fixed NODE), a
#: baseline (CaDM), the path critic, the quadrotor critic.
CASES = [("table1_goal_radial.yaml", "adnode_p2", 0), ("table1_goal_radial.yaml", "fixed_node", 1),
         ("table2_goal_tv5.yaml", "adnode_p2", 2), ("table2_goal_tv5.yaml", "cadm", 0),
         ("table1_goal_radial.yaml", "adnode_p1", 3), ("table1_path_radial.yaml", "adnode_p2", 0),
         ("table3_hover_sinusoidal.yaml", "adnode_p2", 1)]
#: The quadrotor's samples in this test (its preset's 4096 × 40 is slow in float64).
QUADROTOR_SAMPLES = 256


def case_id(scenario: str, kind: str, seed: int) -> str:
    return f"{scenario.removesuffix('.yaml')}/{kind}/{seed}"


def run_float64(scenario: str, kind: str, seed: int, perturb=None) -> dict[str, list]:
    """The first ``STEPS`` steps of one episode in float64, one torch thread: ground-truth
    states [STEPS+1, nx] and applied actions [STEPS, nu]. ``perturb(model)`` may change the
    model before the run (the perturbation tests)."""
    sc = load_scenario(scenario_dir() / scenario)
    model = load_model(REPO / "models" / sc.robot / kind, robot=sc.robot).double()
    if perturb is not None:
        perturb(model)
    settings = replace(sc.settings, dtype="float64")
    if sc.robot == "quadrotor":
        settings = replace(settings, num_samples=QUADROTOR_SAMPLES)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        run = EpisodeRunner(sc, model, settings, step_limit=STEPS).run(seed, record=True)
    finally:
        torch.set_num_threads(threads)
    return {"states": run.states.tolist(), "actions": run.actions.tolist()}


def difference(new: dict[str, list], old: dict[str, list]) -> float:
    """Largest absolute difference of states and actions; inf when the lengths differ."""
    gaps = []
    for key in ("states", "actions"):
        a, b = np.asarray(new[key]), np.asarray(old[key])
        if a.shape != b.shape:
            return float("inf")
        gaps.append(float(np.abs(a - b).max()))
    return max(gaps)


def reference() -> dict[str, dict[str, list]]:
    assert REFERENCE.is_file(), f"{REFERENCE} is missing: write it with --write"
    return json.loads(REFERENCE.read_text())


@pytest.mark.parametrize("scenario,kind,seed", CASES)
def test_the_loop_follows_the_reference_trajectory(scenario, kind, seed):
    old = reference()[case_id(scenario, kind, seed)]
    new = run_float64(scenario, kind, seed)
    gap = difference(new, old)
    assert gap <= TOLERANCE, f"{case_id(scenario, kind, seed)}: {gap:.3g} > {TOLERANCE:g}"


def _nudge_state_net(model) -> None:
    """A change of one weight of the state net by 1e-4 (relative): a behaviour change far
    smaller than any deliberate one."""
    weight = next(p for name, p in model.named_parameters() if name.endswith("weight"))
    with torch.no_grad():
        weight.mul_(1.0 + 1e-4)


@pytest.mark.parametrize("scenario,kind,seed", [CASES[0], CASES[5]])
def test_the_comparison_fails_for_a_changed_episode(scenario, kind, seed):
    old = reference()[case_id(scenario, kind, seed)]
    assert difference(run_float64(scenario, kind, seed, perturb=_nudge_state_net), old) \
        > 100 * TOLERANCE
    assert difference(run_float64(scenario, kind, seed + 1), old) > 100 * TOLERANCE


def test_a_float32_episode_repeats_bit_for_bit_on_this_machine():
    sc = load_scenario(scenario_dir() / "table1_goal_radial.yaml")
    model = load_model(REPO / "models/diffdrive/adnode_p2", robot="diffdrive")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        runs = [EpisodeRunner(sc, model).run(0, record=True) for _ in range(2)]
    finally:
        torch.set_num_threads(threads)
    a, b = (r.record() for r in runs)
    a.pop("wall_s"), b.pop("wall_s")
    assert a == b
    assert np.array_equal(runs[0].states, runs[1].states)


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    REFERENCE.parent.mkdir(parents=True, exist_ok=True)
    REFERENCE.write_text(json.dumps({case_id(*c): run_float64(*c) for c in CASES}) + "\n")
    print(f"wrote {REFERENCE} ({len(CASES)} episodes, {STEPS} steps each)")
