"""The benchmark commands run end to end with tiny sizes and print their tables (no timing is
asserted: benchmarks/README.md records real runs)."""

from __future__ import annotations

import copy
import sys

import pytest
import torch
from adnode_ros.bench.planner import StepCost, case_critic
from adnode_ros.control.mppi import MPPISettings

from adnode_ros import cli

TINY = ["--steps", "2", "--warmup", "1", "--samples", "8", "--horizon", "3", "--threads", "1",
        "--floor-reps", "1"]


def test_bench_planner_prints_every_table(capsys):
    assert cli.main(["bench", "planner", *TINY]) == 0
    out = capsys.readouterr().out
    for heading in ("Per control step, wall clock", "thread CPU time", "Floor per layer",
                    "Targets (issue 8)"):
        assert heading in out
    for case in ("goal", "path", "quadrotor"):
        assert f"| {case} " in out
    assert "[8, 19] × [19, 64]" in out  # the quadrotor state net's first layer as specified


def test_bench_planner_says_when_pytorch_mppi_is_missing(capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "pytorch_mppi", None)  # import fails
    assert cli.main(["bench", "planner", *TINY, "--cases", "goal"]) == 0
    assert "pytorch_mppi is NOT installed" in capsys.readouterr().out


@pytest.mark.parametrize("case", ["goal", "path", "quadrotor"])
def test_step_cost_sums_to_the_critic_without_its_k0_term(case):
    """pytorch_mppi's running cost is the critic's per-step term k = t + 1."""
    preset = {"goal": "diffdrive_goal", "path": "diffdrive_path", "quadrotor": "quadrotor"}
    settings = MPPISettings.preset(preset[case], horizon=4, num_samples=5)
    critic = case_critic(settings, case)
    nx = 10 if case == "quadrotor" else 6
    nu = 4 if case == "quadrotor" else 2
    g = torch.Generator().manual_seed(0)
    states = torch.randn(5, 5, nx, generator=g)
    actions = torch.randn(5, 4, nu, generator=g)
    critic.prepare(states[0, 0], 0.7)
    step_cost = StepCost(critic, 4)
    total = sum(step_cost(states[:, t + 1], actions[:, t], t) for t in range(4))
    # the critic on rows k = 1..H with its references from row 1 on
    later = copy.copy(critic)
    for name in StepCost.REFERENCES:
        if hasattr(critic, name):
            setattr(later, name, getattr(critic, name)[1:])
    torch.testing.assert_close(total, later(states[:, 1:], actions))


def test_bench_train_prints_its_tables(capsys):
    argv = ["bench", "train", "--threads", "1", "--windows", "64", "--max-horizon", "2",
            "--robots", "diffdrive"]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    assert "| diffdrive | 1 " in out and "| diffdrive | 2 " in out
    assert "Over the whole curriculum" in out


def test_bench_eval_prints_serial_batched_and_bound(capsys):
    assert cli.main(["bench", "eval", "--seeds", "2", "--quad-seeds", "1", "--kinds",
                     "adnode_p2", "fixed_node", "--step-limit", "10", "--samples", "32",
                     "--batch", "2", "--sim-steps", "5", "--reps", "2"]) == 0
    out = capsys.readouterr().out
    assert "| goal      | adnode_p2  | 2 |" in out and "| quadrotor | adnode_p2  | 2 |" in out
    assert "Per cell (all its kinds):" in out and "batched/serial >= 2.0" in out
    assert cli.main(["bench", "eval", "--kinds", "nope"]) != 0
    assert "unknown kinds ['nope']" in capsys.readouterr().err
