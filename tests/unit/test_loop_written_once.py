"""The closed loop's pieces are written once (docs/architecture.md, "One closed loop"): one MPPI
step samples and weighs, one episode loop plans, one scenario factory builds simulators. A
second copy (a serial step beside the batched one, a second driver) fails here."""

from __future__ import annotations

import ast
from pathlib import Path

import adnode_ros

PACKAGE = Path(adnode_ros.__file__).parent


def calls(folder: str, name: str) -> list[str]:
    """'module:line' of every call of ``name`` (a function or a method) under ``folder``."""
    found = []
    for path in sorted((PACKAGE / folder).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call):
                f = node.func
                called = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None)
                if called == name:
                    found.append(f"{path.relative_to(PACKAGE)}:{node.lineno}")
    return found


def test_one_mppi_step_samples_and_weighs():
    assert len(calls("control/mppi", "softmax")) == 1, calls("control/mppi", "softmax")
    assert len(calls("control/mppi", "sample")) == 1, calls("control/mppi", "sample")
    # plan_steps (the cores' steps) and MPPI.plan (a batch of one)
    assert len(calls("control", "plan_batch")) == 2, calls("control", "plan_batch")


def test_one_episode_loop_plans():
    assert len(calls("eval", "plan_steps")) == 1, calls("eval", "plan_steps")
    assert len(calls("eval", "run_episodes")) == 2   # EpisodeRunner.run and BatchRunner.run


def test_one_simulator_factory_from_a_scenario():
    for folder in ("eval", "bench"):
        sites = calls(folder, "make_simulator")
        assert all(s.startswith("eval/scenario.py") for s in sites), sites
