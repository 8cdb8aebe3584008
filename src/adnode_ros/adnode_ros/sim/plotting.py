"""Trajectory plots (matplotlib, Agg backend, no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # before pyplot is imported: no display needed
import matplotlib.pyplot as plt
import numpy as np

from adnode_ros.robots.spec import RobotSpec

#: Diff-drive plots: heading arrows every this many steps, arrow length (m), field raster (px).
ARROW_EVERY = 10
ARROW_LENGTH = 0.08
FIELD_RESOLUTION = 200
#: Extent of the diff-drive plot (m): the arena half-size plus the camera margin.
PLOT_HALF = 1.15
_XY_ROBOTS = ("diffdrive",)


def _plot_xy(ax: plt.Axes, states: np.ndarray, field) -> None:
    """x–y path with heading arrows, over the friction field's t (t at step 0) if given."""
    if field is not None:
        g = np.linspace(-PLOT_HALF, PLOT_HALF, FIELD_RESOLUTION)
        xy = np.stack(np.meshgrid(g, g), axis=-1)
        im = ax.imshow(np.asarray(field.t_at(xy, 0)), origin="lower", cmap="Blues",
                       vmin=0.0, vmax=1.0, alpha=0.5,
                       extent=(-PLOT_HALF, PLOT_HALF, -PLOT_HALF, PLOT_HALF))
        plt.colorbar(im, ax=ax, label="slipperiness t")
    x, y, th = states[:, 0], states[:, 1], states[:, 2]
    ax.plot(x, y, "-", color="tab:red", lw=1.5, label="path")
    ax.plot(x[0], y[0], "o", color="tab:green", label="start")
    ax.plot(x[-1], y[-1], "s", color="black", label="end")
    k = np.arange(0, len(states), ARROW_EVERY)
    ax.quiver(x[k], y[k], ARROW_LENGTH * np.cos(th[k]), ARROW_LENGTH * np.sin(th[k]),
              angles="xy", scale_units="xy", scale=1.0, width=0.004, color="tab:red")
    ax.set_xlim(-PLOT_HALF, PLOT_HALF)
    ax.set_ylim(-PLOT_HALF, PLOT_HALF)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper right", fontsize="small")


def plot_trajectory(states: np.ndarray, spec: RobotSpec, path_png: str | Path,
                    title: str = "", field=None) -> Path:
    """Save a plot of one trajectory ``states`` [T, nx] to ``path_png``; returns the path.

    The diff-drive gets its x–y path with heading arrows (over ``field``, a friction field,
    when given); other robots get each state component against time (t = k·dt, s).
    """
    states = np.asarray(states, dtype=float)
    if states.ndim != 2 or states.shape[1] != spec.nx:
        raise ValueError(f"{spec.name}: states must be [T, {spec.nx}], got {states.shape}")
    path_png = Path(path_png)
    path_png.parent.mkdir(parents=True, exist_ok=True)
    if spec.name in _XY_ROBOTS:
        fig, ax = plt.subplots(figsize=(6, 6))
        _plot_xy(ax, states, field)
        ax.set_title(title)
    else:
        fig, axes = plt.subplots(spec.nx, 1, figsize=(7, 1.6 * spec.nx), sharex=True,
                                 squeeze=False)
        t = np.arange(len(states)) * spec.dt
        for i, (ax, label) in enumerate(zip(axes[:, 0], spec.state_labels)):
            ax.plot(t, states[:, i])
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
        axes[-1, 0].set_xlabel("time (s)")
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path_png, dpi=100)
    plt.close(fig)
    return path_png
