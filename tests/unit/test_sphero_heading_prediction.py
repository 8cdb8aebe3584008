"""The Sphero models can predict turning: on held-out closed-loop MPPI runs on the stand-in
(Table 4's starts beyond its seeds, in-process, the true texture label), AD-NODE (Phase 1)'s
one-step heading error is at most 5° on the table and 3° on paper (issue 26; "heading unchanged"
scored 12.3° / 9.8° before the yaw rate entered the state and u_turn became relative), and the
commanded heading never leads the measured one by more than u_turn's 45° (no wind-up by
construction)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from adnode_ros.dynamics import load_model
from adnode_ros.eval.sphero_loop import SpheroEpisodeRunner
from adnode_ros.robots.frames import wrap_angle
from adnode_ros.robots.sphero import ASSIGNED_FRICTION, heading_deg_to_yaw, heading_of

MODELS = Path(__file__).resolve().parents[2] / "models" / "sphero"
#: Held-out runs: seeds past Table 4's 0–9, both tasks, both layouts (table and paper starts).
RUNS = [("goal", "layout1", 20), ("goal", "layout2", 21), ("path", "layout1", 22),
        ("path", "layout2", 23)]
BOUND_DEG = {"table": 5.0, "paper": 3.0}


@pytest.fixture(scope="module")
def closed_loop_runs():
    """(states [T, 7], actions [T−1, 2], labels [T−1]) of each held-out run driven by MPPI on
    AD-NODE (Phase 1) with the true label; one torch thread."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        model = load_model(MODELS / "adnode_p1", robot="sphero")
        out = []
        for task, layout, seed in RUNS:
            runner = SpheroEpisodeRunner(task, layout, model, steps=90)
            ep = runner.episode(seed)
            labels = runner.layout.friction_at(ep.states[:-1, :2])
            out.append((ep.states, ep.actions, labels))
        return model, out
    finally:
        torch.set_num_threads(threads)


def test_phase_1_predicts_the_next_heading_within_the_bound(closed_loop_runs):
    model, runs = closed_loop_runs
    errors = {"table": [], "paper": []}
    with torch.no_grad():
        for states, actions, labels in runs:
            x = torch.as_tensor(states[:-1], dtype=torch.float32)
            u = torch.as_tensor(actions, dtype=torch.float32)
            z = model.encode_env(torch.as_tensor(labels[:, None], dtype=torch.float32))
            pred = model.step(x, u, z).double().numpy()
            err = np.degrees(np.abs(wrap_angle(heading_of(pred) - heading_of(states[1:]))))
            for texture, mu in ASSIGNED_FRICTION.items():
                errors[texture] += err[np.isclose(labels, mu)].tolist()
    means = {t: float(np.mean(e)) for t, e in errors.items()}
    print(f"one-step heading error (deg): {means}, transitions "
          f"{ {t: len(e) for t, e in errors.items()} }")
    for texture, bound in BOUND_DEG.items():
        assert len(errors[texture]) >= 30, texture
        assert means[texture] <= bound, (texture, means)


def test_the_commanded_heading_stays_within_45_degrees_of_the_robot():
    model = load_model(MODELS / "adnode_p2", robot="sphero")
    runner = SpheroEpisodeRunner("goal", "layout2", model, steps=60)
    sim = runner.sim
    gaps = []
    original = sim.step

    def step_and_measure(action, render_frames=0):
        before = heading_of(sim.state)
        out = original(action, render_frames)
        commanded = heading_deg_to_yaw(sim.last_command.heading)
        gaps.append(abs(float(wrap_angle(commanded - before))))
        return out

    sim.step = step_and_measure
    runner.episode(21)
    assert len(gaps) == 60
    assert max(gaps) <= math.pi / 4 + math.radians(0.5)   # + the integer heading's rounding
