"""Trajectory plots of evaluated episodes (matplotlib Figure + Agg canvas, no display).

One PNG per scenario: one panel per model with a few seeds' ground-truth trajectories over
the friction field (diff-drive, t at step 0 of the first plotted seed) with the goal or the
reference path; the mass-spring-damper and the quadrotor plot position against time.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from adnode_ros.eval.scenario import Scenario
from adnode_ros.robots.registry import get_robot

PLOT_HALF = 1.15  # m, diff-drive plot extent (arena half-size + camera margin)
FIELD_RESOLUTION = 120  # px per side of the field raster
PANEL_SIZE = 3.2  # inches
MAX_COLUMNS = 4


def plot_episodes(scenario: Scenario, trajectories: Mapping[str, Sequence[tuple[int, np.ndarray]]],
                  png: str | Path) -> Path:
    """Write ``png``: per model label, its (seed, states [T+1, nx]) trajectories."""
    labels = list(trajectories)
    cols = min(MAX_COLUMNS, max(len(labels), 1))
    rows = max(math.ceil(len(labels) / cols), 1)
    fig = Figure(figsize=(PANEL_SIZE * cols, PANEL_SIZE * rows))
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax, label in zip(axes, labels, strict=False):
        episodes = trajectories[label]
        if scenario.robot == "diffdrive":
            _diffdrive_panel(ax, scenario, episodes)
        else:
            _time_panel(ax, scenario, episodes)
        ax.set_title(label, fontsize=9)
    for ax in axes[len(labels):]:
        ax.set_axis_off()
    fig.suptitle(f"{scenario.name}: {scenario.task}", fontsize=10)
    fig.tight_layout()
    out = Path(png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    return out


def _diffdrive_panel(ax, scenario: Scenario, episodes: Sequence[tuple[int, np.ndarray]]) -> None:
    if episodes:
        grid = np.linspace(-PLOT_HALF, PLOT_HALF, FIELD_RESOLUTION)
        xy = np.stack(np.meshgrid(grid, grid), axis=-1)
        field = scenario.friction_field(episodes[0][0])
        field.reset(episodes[0][0])
        ax.imshow(np.asarray(field.t_at(xy, 0)), origin="lower", cmap="Blues", vmin=0.0,
                  vmax=1.0, alpha=0.4, extent=(-PLOT_HALF, PLOT_HALF, -PLOT_HALF, PLOT_HALF))
    if scenario.task == "goal":
        ax.plot(*scenario.goal, "k*", markersize=9)
    else:
        path = scenario.path()
        pts = path.point_at(np.linspace(0.0, path.length, 400))
        ax.plot(pts[:, 0], pts[:, 1], "k--", lw=0.8)
    for seed, states in episodes:
        ax.plot(states[:, 0], states[:, 1], lw=1.0, label=f"seed {seed}")
        ax.plot(states[0, 0], states[0, 1], "o", markersize=3, color="tab:green")
    ax.set_xlim(-PLOT_HALF, PLOT_HALF)
    ax.set_ylim(-PLOT_HALF, PLOT_HALF)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=7)
    if episodes:
        ax.legend(fontsize=6, loc="upper right")


def _time_panel(ax, scenario: Scenario, episodes: Sequence[tuple[int, np.ndarray]]) -> None:
    dt = get_robot(scenario.robot).dt
    for seed, states in episodes:
        t = np.arange(len(states)) * dt
        if scenario.robot == "msd":
            ax.plot(t, states[:, 0], lw=1.0, label=f"seed {seed}")
        else:
            ax.plot(t, np.linalg.norm(states[:, :3] - scenario.position_reference().position(t),
                                      axis=-1), lw=1.0, label=f"seed {seed}")
    ax.set_xlabel("t (s)", fontsize=8)
    ax.set_ylabel("x (m)" if scenario.robot == "msd" else "position error (m)", fontsize=8)
    ax.tick_params(labelsize=7)
    if episodes:
        ax.legend(fontsize=6)
