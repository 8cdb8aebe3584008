"""Task accounting on hand-made trajectories (lap / fail, goal success, msd error after the
goal) and the paired bootstrap on hand-made data."""

from __future__ import annotations

import math

import numpy as np
import pytest
from adnode_ros.control.paths import stadium_path, stadium_point
from adnode_ros.eval.metrics import GoalMonitor, MSDMonitor, PathMonitor, evaluate_trajectory
from adnode_ros.eval.stats import paired_bootstrap, summarize
from adnode_ros.eval.table_summary import format_cell, paper_value

OFFSET = 0.02  # m, inside the stadium (less than its 0.4 m radius)


def stadium_run(arc_lengths: np.ndarray) -> np.ndarray:
    """Diff-drive states [K, 6] OFFSET m to the left (inside) of the CCW stadium."""
    path = stadium_path()
    xy = stadium_point(arc_lengths)
    heading = path.heading_at(arc_lengths)
    normal = np.stack([-np.sin(heading), np.cos(heading)], axis=-1)
    states = np.zeros((len(arc_lengths), 6))
    states[:, :2] = xy + OFFSET * normal
    return states


def test_a_full_lap_ends_when_the_arc_length_reaches_the_path_length():
    length = stadium_path().length
    step = 0.012  # m per control step (0.3 m/s · 0.04 s)
    s = np.arange(0.0, length + 0.5, step)
    result = evaluate_trajectory(PathMonitor(stadium_path(), 1.0), stadium_run(s))
    assert result["lap_complete"]
    assert result["lap_steps"] == result["steps"] == math.ceil(length / step - 1e-9)
    assert result["rmse_m"] == pytest.approx(OFFSET, abs=2e-4)
    assert result["progress_m"] == pytest.approx(length, abs=step)


def test_an_unfinished_lap_is_a_fail_counted_as_the_fail_rmse():
    s = np.arange(0.0, 0.6 * stadium_path().length, 0.012)
    result = evaluate_trajectory(PathMonitor(stadium_path(), 1.0), stadium_run(s))
    assert not result["lap_complete"] and result["lap_steps"] is None
    assert result["rmse_m"] == 1.0
    assert result["driven_rmse_m"] == pytest.approx(OFFSET, abs=2e-4)


def test_driving_backwards_across_the_start_is_no_progress():
    s = -np.arange(0.0, 1.0, 0.012)  # clockwise from the start
    result = evaluate_trajectory(PathMonitor(stadium_path(), 1.0), stadium_run(s))
    assert not result["lap_complete"] and result["progress_m"] < -0.9


def test_goal_success_at_the_first_step_within_tolerance():
    x = np.array([1.0, 0.5, 0.1, 0.0105, 0.0099, 0.0])
    states = np.zeros((len(x), 6))
    states[:, 0] = x
    result = evaluate_trajectory(GoalMonitor((0.0, 0.0), 0.01), states)
    assert result["success"] and result["steps_to_goal"] == 4 and result["steps"] == 4
    miss = evaluate_trajectory(GoalMonitor((0.0, 0.0), 0.01), states[:4])
    assert not miss["success"] and miss["min_distance_m"] == pytest.approx(0.0105)


def test_msd_errors_run_from_the_first_step_meeting_both_tolerances():
    states = np.array([[0.5, 0.0], [0.005, 0.02],   # inside 10 mm but too fast
                       [0.004, 0.003], [-0.002, 0.0], [0.0, -0.004]])
    result = evaluate_trajectory(MSDMonitor(0.0, 0.01, 0.01), states)
    assert result["goal_met"] and result["goal_step"] == 2
    assert result["position_rmse_mm"] == pytest.approx(math.sqrt((16 + 4 + 0) / 3))
    assert result["velocity_rmse_mm_s"] == pytest.approx(math.sqrt((9 + 0 + 16) / 3))
    never = evaluate_trajectory(MSDMonitor(0.0, 0.01, 0.01), states[:2])
    assert not never["goal_met"] and math.isnan(never["position_rmse_mm"])


def test_paired_bootstrap_of_a_constant_difference_is_that_difference():
    a = {s: 0.02 + 0.001 * s for s in range(20)}
    b = {s: v + 0.01 for s, v in a.items()}
    d = paired_bootstrap(a, b)
    assert d.n == 20 and d.mean == pytest.approx(-0.01)
    assert d.low == pytest.approx(-0.01) and d.high == pytest.approx(-0.01) and d.excludes_zero


def test_paired_bootstrap_pairs_by_seed_and_drops_missing_and_nan():
    a = {0: 1.0, 1: 0.0, 2: 1.0, 3: float("nan"), 4: 1.0}
    b = {0: 0.0, 1: 0.0, 2: 1.0, 3: 0.0, 5: 0.0}
    d = paired_bootstrap(a, b, resamples=2000)
    assert d.n == 3 and d.mean == pytest.approx(1 / 3)
    assert d.low == pytest.approx(0.0) and d.high == pytest.approx(1.0) and not d.excludes_zero
    assert paired_bootstrap({0: 1.0}, {1: 1.0}) is None


def test_paired_bootstrap_interval_matches_the_normal_approximation():
    rng = np.random.default_rng(3)
    diff = rng.normal(0.5, 1.0, 400)
    d = paired_bootstrap(dict(enumerate(diff)), dict.fromkeys(range(400), 0.0))
    half = 1.96 * diff.std() / math.sqrt(400)
    assert d.low == pytest.approx(diff.mean() - half, abs=0.02)
    assert d.high == pytest.approx(diff.mean() + half, abs=0.02)


def test_cells_print_the_fail_bound_and_the_paper_values():
    assert summarize([1.0, 3.0]).std == pytest.approx(1.0)
    assert format_cell("path_rmse_m", [0.02, 0.04], 0) == "0.0300 ± 0.0100 (n 2)"
    assert format_cell("path_rmse_m", [0.02, 1.0], 1).startswith("> 0.1 (0.5100 ± 0.4900")
    assert format_cell("success_pct", [100.0, 0.0, 100.0, 100.0], 1) == \
        "75 ± 43 (n 4, 1 fail)"
    doc = {"t": {"a": {"m": [0.0206, 0.0116], "x": ">0.1", "s": 98}, "l": [[1.0, 2.0]]}}
    assert paper_value(doc, ("t", "a", "m")) == "0.0206 ± 0.0116"
    assert paper_value(doc, ("t", "a", "x")) == "> 0.1"
    assert paper_value(doc, ("t", "a", "s")) == "98"
    assert paper_value(doc, ("t", "l", 0), digits=3) == "1.000 ± 2.000"
    assert paper_value(doc, ("t", "nope")) == "–" and paper_value(None, ("t",)) == "–"
