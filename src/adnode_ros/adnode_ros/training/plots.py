"""Loss-curve plots (matplotlib's Agg canvas; no pyplot, no global backend change)."""

from __future__ import annotations

import os
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from adnode_ros.training.loop import LossHistory

#: Series that are bookkeeping, not losses.
NOT_LOSSES = ("horizon", "lr")


def plot_losses(history: LossHistory, png_path: str | os.PathLike,
                title: str | None = None) -> Path:
    """One panel per training stage with its loss series per epoch (log scale) and the
    curriculum horizon, if any, on a second axis; writes ``png_path`` and returns it."""
    stages = list(dict.fromkeys(k.split("/")[0] for k in history))
    if not stages:
        raise ValueError("empty loss history: nothing to plot")
    fig = Figure(figsize=(5.0 * len(stages), 3.6), layout="constrained")
    FigureCanvasAgg(fig)
    for i, stage in enumerate(stages):
        ax = fig.add_subplot(1, len(stages), i + 1)
        for key, values in history.items():
            st, series = key.split("/", 1)
            if st == stage and series not in NOT_LOSSES:
                ax.plot(range(1, len(values) + 1), values, label=series)
        ax.set_yscale("log")
        ax.set_xlabel("epoch")
        ax.set_ylabel("loss (normalised MSE)")
        ax.set_title(stage)
        ax.legend(loc="upper right", fontsize=8)
        horizon = history.get(f"{stage}/horizon")
        if horizon and len(set(horizon)) > 1:
            ax2 = ax.twinx()
            ax2.step(range(1, len(horizon) + 1), horizon, where="post", color="grey", lw=0.8)
            ax2.set_ylabel("curriculum horizon (steps)", color="grey")
    if title:
        fig.suptitle(title)
    out = Path(png_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    return out
