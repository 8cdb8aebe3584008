"""``adnode eval sphero --quick`` through the ROS graph: each episode starts the sim_sphero graph
with the planner (sim_bridge, camera_blob_tracker, state_estimator, texture_labeler,
latent_inference, mppi_planner: separate processes) and a goal_monitor in lock-step, writes raw
records and trajectories, ``--resume`` runs nothing twice, and ``adnode eval report`` puts the
Table 4 section and its criterion into RESULTS.md."""

from __future__ import annotations

import json
import math

import numpy as np
from adnode_ros.cli import main as adnode
from adnode_ros.eval import table4


def test_quick_table4_runs_through_the_graph_and_resumes(tmp_path, capsys):
    out = tmp_path / "results"
    args = ["eval", "sphero", "--quick", "--out", str(out), "--threads", "1",
            "--log-dir", str(tmp_path / "logs")]
    assert adnode(args) == 0
    raw = out / "raw" / "table4"
    assert (tmp_path / "logs" / table4.scenario_name("goal", "layout1") / "adnode_p2_seed0"
            / "node_container.log"   # the pipeline's nodes, as the graph runs them
            ).is_file()
    records = {m: [json.loads(line) for line in (raw / f"{m}.jsonl").read_text().splitlines()]
               for m in table4.MODELS}
    for model, recs in records.items():
        # one run per task and layout
        assert [(r["task"], r["layout"]) for r in recs] == [
            (task, layout) for task in table4.TASKS for layout in table4.LAYOUTS]
        for r in recs:
            steps = table4.QUICK_STEPS[r["task"]]
            assert r["steps"] == steps and r["backend"] == "sim" and r["quick"]
            start = table4.start_pose(r["task"], r["seed"])
            assert r["start"] == np.round(start, 4).tolist()   # both models, the same start
            with np.load(raw / "trajectories" / r["scenario"] / f"{model}_seed0.npz") as f:
                states = f["states"]
            assert states.shape == (steps + 1, 7)   # [x, y, cos θ, sin θ, ẋ, ẏ, ω]
            # the monitor recorded the episode from its first state: the start pose, at rest
            np.testing.assert_allclose(states[0, :2], start[:2], atol=1e-4)
            turn = math.atan2(states[0, 3], states[0, 2]) - start[2]
            assert abs(math.remainder(turn, 2 * math.pi)) < 1e-3
            np.testing.assert_allclose(states[0, 4:], 0.0, atol=1e-6)
            # the monitor hears the planner's per-step diagnostics over /diagnostics, whose
            # publisher no start gate waits for: a 30-step quick run on a loaded machine may
            # be over before the planner's and the monitor's endpoints matched (CI, 2 cores:
            # one record of eight had none)
            compute = r["planner_compute_ms_median"]
            assert compute is None or compute > 0.0
            ess = r["effective_samples_median"]
            assert (ess is None or ess >= 1.0) and not r["left_table"]
            if r["task"] == "goal":   # the planner drove it toward the table centre
                assert r["min_distance_mm"] < 1e3 * np.hypot(*start[:2]) - 100.0, r
            else:   # it followed the circle it starts on (no lap in a quick run: 30 steps,
                # 128 samples, of which the first 5 warm up; measured 0.09 m with the
                # sphero_path preset of 2026-12-23)
                assert not r["lap_required"] and r["progress_m"] > 0.05
                assert table4.metric_value("path", r) < 100.0, r
    for key in ("planner_compute_ms_median", "effective_samples_median"):
        assert any(r[key] is not None for recs in records.values() for r in recs), key
    text = (out / "table4.md").read_text()
    assert "Goal-reaching Layout 1 (paper)" in text and "(n 1)" in text
    assert "fail" not in text.split("Paired differences")[0].split("| Fixed NODE |")[1]
    assert "quick: not comparable" in text
    before = {m: (raw / f"{m}.jsonl").read_text() for m in table4.MODELS}
    capsys.readouterr()
    assert adnode([*args, "--resume"]) == 0
    assert "table4 [" not in capsys.readouterr().out   # no episode ran again
    assert before == {m: (raw / f"{m}.jsonl").read_text() for m in table4.MODELS}
    report = tmp_path / "RESULTS.md"
    assert adnode(["eval", "report", "--results", str(out), "--out", str(report)]) == 0
    results = report.read_text()
    assert "## Table 4: Sphero BOLT stand-in (sim)" in results
    # quick records are not the full protocol's: the criterion stays undecided
    assert "Table 4 goal-reaching (Sphero stand-in)" in results
    assert "undecided" in next(line for line in results.splitlines()
                               if line.startswith("| Table 4 goal-reaching"))
