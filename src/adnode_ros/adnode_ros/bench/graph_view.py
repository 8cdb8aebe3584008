"""``adnode bench graph --view``: what the live view costs the pipeline. Each profile runs in
alternated pairs, without and with the view (the live_view node, the planner's rollout markers
at their shipped rate and size, and a Foxglove protocol client connected and subscribed to every
channel, as the Foxglove app would be); the report gives each pair's with / without ratio of the
frame → path p50 and p99 and their medians over the pairs, measured in the same run."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from adnode_ros.bench.common import median, p99, table
from adnode_ros.graph import GRAPH_ROBOTS, VIEW_NODE
from adnode_ros.launching import NodeProcess
from adnode_ros.viewer.client import FoxgloveClient

#: How long the bench waits for the view's server, wall s.
VIEW_CONNECT_S = 120.0


def view_overrides(overrides: dict[str, dict]) -> dict[str, dict]:
    """``overrides`` with the planner's rollout markers on (their shipped count and rate)."""
    return {**overrides, "mppi_planner": {**overrides.get("mppi_planner", {}),
                                          "publish_rollouts": True}}


def start_view(graph: str, port: int, log_dir: Path, env: dict[str, str]) -> NodeProcess:
    """The live view of ``graph`` on ``port`` (defaults otherwise: no latent decoding)."""
    return NodeProcess(VIEW_NODE, {"robot": GRAPH_ROBOTS[graph], "port": port,
                                   "use_sim_time": True}, log_dir=log_dir, env=env)


def connect_viewer(port: int) -> FoxgloveClient:
    """A client subscribed to every channel the view advertises."""
    return FoxgloveClient("127.0.0.1", port, connect_timeout_s=VIEW_CONNECT_S)


def view_ratios(pairs: list[tuple[str, np.ndarray, np.ndarray]]) -> list[list[str]]:
    """Rows of (profile, pair, p50 / p99 without, with, with / without), then per profile the
    median ratio over its pairs; ``pairs`` holds (profile, latencies without, with) per pair."""
    rows, by_profile = [], {}
    for i, (name, plain, viewed) in enumerate(pairs):
        ratio = [f(viewed) / f(plain) for f in (median, p99)]
        by_profile.setdefault(name, []).append(ratio)
        rows.append([name, str(sum(n == name for n, _, _ in pairs[:i + 1])),
                     f"{median(plain):.1f} / {p99(plain):.1f}",
                     f"{median(viewed):.1f} / {p99(viewed):.1f}",
                     f"{ratio[0]:.3f} / {ratio[1]:.3f}"])
    for name, ratios in by_profile.items():
        r = np.asarray(ratios)
        rows.append([name, "median", "", "", f"**{np.median(r[:, 0]):.3f} / "
                     f"{np.median(r[:, 1]):.3f}**"])
    return rows


def view_report(pairs: list[tuple[str, np.ndarray, np.ndarray]],
                received: list[tuple[str, dict[str, int]]]) -> list[str]:
    """The report's section of the view pairs."""
    counts = [[name, ", ".join(f"{t} {n}" for t, n in sorted(c.items()))]
              for name, c in received]
    return ["", "The live view (``--view``: live_view node, the planner's rollout markers at "
            "their shipped 32 rollouts every 5 planned steps, a Foxglove protocol client "
            "subscribed to every channel) against the same graph without it, alternated pairs "
            "in this run, frame → path wall ms (p50 / p99):", "",
            table(["profile", "pair", "without", "with the view", "with / without"],
                  view_ratios(pairs)), "",
            "What the client received in each run with the view:", "",
            table(["profile", "messages per channel"], counts)]
