"""Lap progress that follows the path locally (issue 15): a figure-eight followed for a lap is
scored complete with its true RMSE, and every recorded stadium (and Sphero circle) lap gives the
same lap-end step and RMSE as the closest-point progress of before — kept below as a copy,
inside this test only, so the records of path tables run with the old code stay valid."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from adnode_ros.control.paths import (
    LapProgress,
    PolylinePath,
    sphero_circle_path,
    stadium_path,
    waypoint_path,
)
from adnode_ros.eval.metrics import PathMonitor, evaluate_trajectory
from adnode_ros.eval.scenario import load_scenario, scenario_dir
from adnode_ros.eval.table4 import path_metrics

ROOT = Path(__file__).resolve().parents[2]
RECORDED = sorted(ROOT.glob("results/raw/*/trajectories/*path*/*.npz"))
FAIL_RMSE_M = 1.0
STEP_M = 0.3 * 0.04   # v_ref · dt


def old_path_metrics(path: PolylinePath, states: np.ndarray, fail_rmse_m: float = FAIL_RMSE_M
                     ) -> dict:
    """The PathMonitor + LapProgress of before issue 15 (closest point of the whole path at
    every step, the change wrapped to [−L/2, L/2) on a closed path), as evaluate_trajectory
    reports it."""
    states = np.asarray(states, dtype=float)
    length = path.length
    start = float(path.closest(states[0, :2])[0])
    target = length if path.closed else length - start
    last, progress, sq_sum, count, lap = start, 0.0, 0.0, 0, None
    step = 0
    for step, state in enumerate(states):
        s, dist = (float(v) for v in path.closest(state[:2]))
        if step > 0:
            delta = s - last
            if path.closed:
                delta = (delta + length / 2.0) % length - length / 2.0
            progress += delta
            last = s
        sq_sum += dist ** 2
        count += 1
        if progress >= target:
            lap = step
            break
    driven = float(np.sqrt(sq_sum / max(count, 1)))
    return {"lap_complete": lap is not None, "rmse_m": driven if lap is not None
            else fail_rmse_m, "driven_rmse_m": driven, "lap_steps": lap,
            "progress_m": progress, "steps": step}


def recorded_path(npz: Path) -> PolylinePath:
    scenario = npz.parent.name
    if scenario.startswith("table4"):
        return sphero_circle_path()
    return load_scenario(scenario_dir() / f"{scenario}.yaml").path()


def test_the_recorded_laps_are_there():
    """The comparison below covers the path tables' recorded trajectories."""
    tables = {p.parents[2].name for p in RECORDED}
    assert {"table1", "table2", "table5", "table4"} <= tables, tables
    assert len(RECORDED) >= 100


@pytest.mark.parametrize("npz", RECORDED, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_every_recorded_lap_scores_as_before(npz: Path):
    states = np.load(npz)["states"]
    path = recorded_path(npz)
    if npz.parent.name.startswith("table4"):   # the Sphero table scores with its own helper
        new = path_metrics(states.astype(float))
        old = old_path_metrics(path, states)
        end = old["lap_steps"] + 1 if old["lap_complete"] else len(states)
        _, d = path.closest(states[:end, :2].astype(float))
        assert new["lap_complete"] == old["lap_complete"]
        assert new["lap_steps"] == (old["lap_steps"] if old["lap_complete"] else len(states) - 1)
        assert new["mean_distance_mm"] == 1e3 * float(np.mean(d))
        assert new["progress_m"] == round(old["progress_m"], 4)
        return
    new = evaluate_trajectory(PathMonitor(path, FAIL_RMSE_M), states)
    old = old_path_metrics(path, states)
    assert new == old   # the same lap-end step, RMSE, progress: bit for bit


def stadium_drive(seed: int, wobble_m: float, steps: int = 800) -> np.ndarray:
    """States [steps, 2] along the stadium at v_ref with a lateral wobble of up to
    ``wobble_m`` (m) and noise, from a perturbed start (docs/architecture.md's 20 runs)."""
    rng = np.random.default_rng(seed)
    path = stadium_path()
    s = rng.uniform(-0.05, 0.05) + STEP_M * np.arange(steps) * rng.uniform(0.8, 1.2)
    normal = path.heading_at(s) + math.pi / 2
    offset = wobble_m * np.sin(2 * math.pi * s / rng.uniform(0.5, 2.0)) \
        + rng.normal(0.0, 0.005, steps)
    return path.point_at(s) + offset[:, None] * np.stack([np.cos(normal), np.sin(normal)], -1)


@pytest.mark.parametrize("seed, wobble_m", [(0, 0.01), (1, 0.05), (2, 0.15), (3, 0.3)])
def test_stadium_laps_far_off_the_path_still_score_as_before(seed, wobble_m):
    """Beyond the recorded laps (driven RMSE <= 34 mm): laps wobbling up to 0.3 m off."""
    path = stadium_path()
    states = stadium_drive(seed, wobble_m)
    new = evaluate_trajectory(PathMonitor(path, FAIL_RMSE_M), states)
    assert new == old_path_metrics(path, states)
    assert new["lap_complete"]


def figure_eight(a: float = 0.6, points: int = 1200) -> PolylinePath:
    """The lemniscate of Gerono x = a·sin t, y = a·sin t·cos t as a closed path: it crosses
    itself at right angles at the origin (t = 0 and t = π)."""
    t = np.arange(points) * (2 * math.pi / points)
    return waypoint_path(np.stack([a * np.sin(t), a * np.sin(t) * np.cos(t)], -1), closed=True)


def followed(path: PolylinePath, start_s: float, offset_m: float, steps: int) -> np.ndarray:
    """States [steps, 2]: the path point at start_s + k·STEP_M, ``offset_m`` to its left."""
    s = start_s + STEP_M * np.arange(steps)
    left = path.heading_at(s) + math.pi / 2
    return path.point_at(s) + offset_m * np.stack([np.cos(left), np.sin(left)], -1)


def test_a_followed_figure_eight_lap_is_complete_with_its_true_rmse():
    path = figure_eight()
    start_s = 0.25 * path.length          # on the right lobe, away from the crossing
    laps = path.length / STEP_M
    lap_step = math.ceil(laps)
    assert 0.05 < lap_step - laps < 0.95  # the lap ends mid-step: no rounding at the boundary
    states = followed(path, start_s, 0.010, lap_step + 40)
    # the crossing is real: the whole path's closest point jumps to the other branch there
    s_all = path.closest(states[:lap_step])[0]
    jumps = np.abs((np.diff(s_all) + path.length / 2) % path.length - path.length / 2)
    assert jumps.max() > 0.25 * path.length
    result = evaluate_trajectory(PathMonitor(path, FAIL_RMSE_M), states)
    assert result["lap_complete"] and result["lap_steps"] == lap_step
    # the true RMSE: RMS distance to the closest path point over steps 0 … lap end
    _, dist = path.closest(states[:lap_step + 1])
    assert result["rmse_m"] == pytest.approx(float(np.sqrt(np.mean(dist ** 2))), rel=1e-12)
    assert 0.0085 < result["rmse_m"] <= 0.010 + 1e-6   # 10 mm off, less where branches cross
    assert result["progress_m"] == pytest.approx(path.length, abs=STEP_M)
    # before issue 15 the same lap was a fail (progress jumps back at the crossing)
    assert not old_path_metrics(path, states)["lap_complete"]


def test_figure_eight_driven_backwards_makes_negative_progress():
    path = figure_eight()
    forward = followed(path, 0.75 * path.length, 0.0, 200)
    lap = LapProgress(path, forward[-1])
    for xy in forward[::-1][1:]:
        lap.update(xy)
    assert lap.progress == pytest.approx(-199 * STEP_M, abs=1e-6) and not lap.complete
    assert lap.reacquired == 0


def test_an_open_self_crossing_path_is_followed_step_by_step():
    """An open 'alpha' loop (down the stem, round the loop, across the stem and out): the
    progress advances one step's travel at a time through the crossing and completes at the
    path's end; the whole path's closest point jumps round the loop there."""
    t = np.linspace(-2.2, 2.2, 600)
    path = waypoint_path(np.stack([0.3 * (t ** 2 - 1.0), 0.12 * t * (t ** 2 - 1.0)], -1))
    states = followed(path, 0.0, -0.005, math.ceil(path.length / STEP_M) + 20)
    lap = LapProgress(path, states[0])
    progress = [0.0]
    for xy in states[1:]:
        progress.append(lap.update(xy))
        if lap.complete:
            break
    assert len(progress) - 1 == math.ceil(path.length / STEP_M)
    steps = np.diff(progress)
    assert np.all(np.abs(steps[:-1] - STEP_M) < 1e-3), steps.min()
    s_all = path.closest(states[:len(progress)])[0]
    assert np.abs(np.diff(s_all)).max() > 0.6   # the loop: the jump the old progress made
    assert lap.reacquired == 0


def test_a_robot_that_leaves_the_branch_is_reacquired():
    """Teleported to the far side of the stadium (a lost track), the progress takes the whole
    path's closest point again, as before."""
    path = stadium_path()
    lap = LapProgress(path, path.point_at(0.0))
    lap.update(path.point_at(0.01))
    lap.update(path.point_at(0.5 * path.length))
    assert lap.reacquired == 1   # the jump of L/2 − 0.01 m is taken, as before
    assert lap.progress == pytest.approx(0.5 * path.length, abs=1e-9)


def test_closest_near_searches_around_the_joint_of_a_closed_path():
    path = stadium_path()
    length = path.length
    near = path.segments_near(0.01, 0.1)
    starts = path.arc_length[:-1]
    assert near[0] and near[np.searchsorted(starts, 0.1) - 1]
    assert near[-1] and near[np.searchsorted(starts, length - 0.09)]
    assert not near[np.searchsorted(starts, 0.2)] and not near[len(near) // 2]
    xy = path.point_at(length - 0.05)
    s, d, s_all, d_all = path.closest_near(xy, 0.02, 0.1)
    assert (s, d) == (s_all, d_all) == tuple(float(v) for v in path.closest(xy))
    far = path.point_at(0.5 * length)   # outside the window: the window's best only
    s, d, s_all, d_all = path.closest_near(far, 0.0, 0.1)
    assert d > 0.7 and d_all == pytest.approx(0.0, abs=1e-9)
    assert s_all == pytest.approx(0.5 * length, abs=1e-9) and (s <= 0.1 or s >= length - 0.1)
    open_path = waypoint_path([(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)])
    np.testing.assert_array_equal(open_path.segments_near(0.5, 0.2), [True, False])
    np.testing.assert_array_equal(open_path.segments_near(1.0, 0.0), [True, True])
    with pytest.raises(ValueError, match="search window"):
        LapProgress(path, (0.0, -0.4), search_m=0.0)
