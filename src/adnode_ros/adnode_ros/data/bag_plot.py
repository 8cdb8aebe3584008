"""``adnode bag plot``: figures of a recorded bag for a user without a viewer (matplotlib, PNG).

From any bag this package records (the robot named in its metadata):

- ``trajectory.png``: the path, coloured by the environment factor the robot met at each
  step (``/sim/env_factors``: the friction of the diff-drive or the Sphero stand-in, the wind
  d_x of the quadrotor; the factor field itself is not in a bag). Planar robots: x–y;
  the quadrotor: x–y and x–z side by side; the mass-spring-damper: position over time.
- ``signals.png``: over time, the latent z̃ the latent node published (``/robot/latent``),
  the environment factors and the applied commands (``/cmd_applied``), each where the bag has it.

States come from ``/sim/ground_truth``, else ``/robot/odom`` (a hardware bag). A bag without
states or commands, or recorded for no robot, is an error naming what is missing.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # before pyplot is imported: no display needed
import matplotlib.pyplot as plt
import numpy as np

from adnode_ros.data.bag_io import BagError, BagReader
from adnode_ros.data.dataset import MAX_STEP_FACTOR
from adnode_ros.data.messages import (
    CMD_APPLIED_TOPIC,
    ENV_TOPIC,
    GROUND_TRUTH_TOPIC,
    LATENT_TOPIC,
    NS_PER_S,
    ODOM_TOPIC,
    header_stamp_ns,
    joint_fields_to_latent,
    joint_state_to_env,
    odometry_to_state,
    twist_to_action,
)
from adnode_ros.robots import RobotSpec, get_robot

#: Robots plotted in the plane (x, y are the first two state components).
PLANAR = ("diffdrive", "sphero")


@dataclass(frozen=True)
class Series:
    """One topic's header stamps (s from the bag's first state) and values [n, k]."""

    t: np.ndarray
    values: np.ndarray


@dataclass(frozen=True)
class BagSignals:
    """What :func:`read_signals` found in a bag: the robot, and each series (None: absent)."""

    spec: RobotSpec
    state_topic: str
    states: Series
    commands: Series
    env: Series | None
    latent: Series | None


def read_signals(path: str | Path) -> BagSignals:
    """The states, commands, environment factors and latents of the bag at ``path``."""
    path = Path(path)
    with BagReader(path) as bag:
        if bag.robot is None:
            raise BagError(f"{path}: the bag records no robot (metadata custom_data "
                           f"'robot'); it cannot be plotted")
        spec = get_robot(bag.robot)
        topics = bag.topics
        state_topic = next((t for t in (GROUND_TRUTH_TOPIC, ODOM_TOPIC) if t in topics), None)
        if state_topic is None or CMD_APPLIED_TOPIC not in topics:
            raise BagError(f"{path}: a plot needs states ({GROUND_TRUTH_TOPIC} or {ODOM_TOPIC}) "
                           f"and {CMD_APPLIED_TOPIC}; the bag has {', '.join(sorted(topics))}")
        decoders = {state_topic: lambda m: odometry_to_state(spec, m),
                    CMD_APPLIED_TOPIC: lambda m: twist_to_action(spec, m),
                    ENV_TOPIC: lambda m: joint_state_to_env(spec, m),
                    LATENT_TOPIC: lambda m: joint_fields_to_latent(m.name, m.position)[0]}
        wanted = [t for t in decoders if t in topics]
        raw: dict[str, dict[int, np.ndarray]] = {t: {} for t in wanted}
        for topic, _, msg in bag.messages(wanted):
            stamp = header_stamp_ns(msg)
            try:
                raw[topic].setdefault(stamp, decoders[topic](msg))   # a repeat: the first
            except ValueError as err:
                raise BagError(f"{path}: bad message on {topic} (header stamp {stamp} ns): "
                               f"{err}") from None
    if not raw[state_topic] or not raw[CMD_APPLIED_TOPIC]:
        raise BagError(f"{path}: no messages on {state_topic} or {CMD_APPLIED_TOPIC}")
    origin = min(raw[state_topic])

    def series(topic: str) -> Series | None:
        if not raw.get(topic):
            return None
        stamps = sorted(raw[topic])
        return Series((np.array(stamps, dtype=np.int64) - origin) / NS_PER_S,
                      np.stack([raw[topic][s] for s in stamps]))

    return BagSignals(spec, state_topic, series(state_topic), series(CMD_APPLIED_TOPIC),
                      series(ENV_TOPIC), series(LATENT_TOPIC))


def _factor_at_states(signals: BagSignals) -> np.ndarray | None:
    """The first environment factor at each state's stamp (the latest one before it)."""
    env = signals.env
    if env is None:
        return None
    index = np.clip(np.searchsorted(env.t, signals.states.t, side="right") - 1, 0, None)
    return env.values[index, 0]


def _broken(t: np.ndarray, dt: float, *columns: np.ndarray) -> list[np.ndarray]:
    """``columns`` with NaN after every gap in ``t`` longer than :data:`MAX_STEP_FACTOR` steps
    (an episode start or a lost step), so a line plot does not join episodes."""
    cut = np.flatnonzero(np.diff(t) > MAX_STEP_FACTOR * dt) + 1
    return [np.insert(np.asarray(c, dtype=float), cut, np.nan) for c in columns]


def _coloured_path(ax: plt.Axes, t: np.ndarray, dt: float, a: np.ndarray, b: np.ndarray,
                   colour: np.ndarray | None, labels: tuple[str, str]):
    ax.plot(*_broken(t, dt, a, b), "-", color="0.6", lw=0.8)
    mappable = ax.scatter(a, b, c=colour if colour is not None else "tab:red", s=8,
                          cmap="viridis")
    ax.plot(a[0], b[0], "o", color="tab:green", label="start")
    ax.plot(a[-1], b[-1], "s", color="black", label="end")
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return mappable if colour is not None else None


def plot_trajectory_png(signals: BagSignals, out: Path, title: str) -> Path:
    """``trajectory.png`` (module docstring)."""
    spec, x = signals.spec, signals.states.values
    colour = _factor_at_states(signals)
    factor = spec.env_factor_labels[0] if colour is not None else ""
    if spec.name == "msd":
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.plot(*_broken(signals.states.t, spec.dt, signals.states.t, x[:, 0]))
        ax.set_xlabel("time (s)")
        ax.set_ylabel(spec.state_labels[0])
        ax.grid(True, alpha=0.3)
        mappables = []
    else:
        pairs = [(0, 1)] if spec.name in PLANAR else [(0, 1), (0, 2)]
        fig, axes = plt.subplots(1, len(pairs), figsize=(6 * len(pairs), 5.5), squeeze=False)
        mappables = [_coloured_path(ax, signals.states.t, spec.dt, x[:, i], x[:, j], colour,
                                    (f"{spec.state_labels[i]} (m)", f"{spec.state_labels[j]} (m)"))
                     for ax, (i, j) in zip(axes[0], pairs)]
    for m in mappables:
        if m is not None:
            fig.colorbar(m, ax=m.axes, label=f"{factor} at the robot ({ENV_TOPIC})")
    fig.suptitle(title)
    fig.tight_layout()
    path = out / "trajectory.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_signals_png(signals: BagSignals, out: Path, title: str) -> Path:
    """``signals.png`` (module docstring)."""
    spec = signals.spec
    panels = [(f"latent z̃ ({LATENT_TOPIC})", signals.latent,
               [f"z{i}" for i in range(signals.latent.values.shape[1])]
               if signals.latent is not None else []),
              (f"environment factors ({ENV_TOPIC})", signals.env, list(spec.env_factor_labels)),
              (f"applied command ({CMD_APPLIED_TOPIC})", signals.commands,
               list(spec.action_labels))]
    panels = [p for p in panels if p[1] is not None]
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.6 * len(panels)), sharex=True,
                             squeeze=False)
    for ax, (name, series, labels) in zip(axes[:, 0], panels):
        for k, label in enumerate(labels):
            ax.step(series.t, series.values[:, k], where="post", label=label, lw=1.0)
        ax.set_ylabel(name, fontsize="small")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="x-small", ncol=min(len(labels), 4))
    axes[-1, 0].set_xlabel(f"time (s) from the first state on {signals.state_topic}")
    fig.suptitle(title)
    fig.tight_layout()
    path = out / "signals.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_bag(path: str | Path, out: str | Path | None = None) -> list[Path]:
    """Write the bag's figures (module docstring) into ``out`` (default ``<bag>_plots`` beside
    the bag, which stays as it was); returns their paths."""
    path = Path(path)
    signals = read_signals(path)
    out = Path(out) if out is not None else path.with_name(f"{path.name}_plots")
    out.mkdir(parents=True, exist_ok=True)
    title = (f"{path.name}: {signals.spec.name}, {len(signals.states.t)} states over "
             f"{signals.states.t[-1]:.1f} s")
    return [plot_trajectory_png(signals, out, title), plot_signals_png(signals, out, title)]
