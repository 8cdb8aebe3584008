#!/usr/bin/env python3
"""Realtime soak of the diff-drive graph (issue 9; a script, not a CI test).

bag_player --loop replays a pre-rendered bag (at most 30 s: the overhead camera at 50 fps, its
camera_info and the applied commands of a sim drive) with /clock, into camera_blob_tracker ->
state_estimator -> latent_inference (AD-NODE P2) -> mppi_planner in realtime mode (25 Hz: one
command per odometry), in one node container as ``adnode graph`` runs them (``--separate``: each
node its own process), each node with its params file from config/. Runs
``--minutes`` of wall time, then checks what the issue asks:

* memory flat: every process's RSS grows < 5 % from the end of the first minute to the end;
* steady rate: the planner's control period (wall time between its per-step diagnostics,
  which it publishes with each command) has, in every minute, a mean within 1 % of the nominal
  40 ms and a 99th percentile <= 1.5 x nominal; the period spanning a loop seam (a stamp gap
  > 3·dt: each pass is a new episode) is skipped;
* each process's CPU share (% of one core) and the command sources are recorded.

Writes ``<out>/soak.json`` and ``<out>/soak.md`` and prints the table; exit 0 when every check
passes. Example: ``.venv/bin/python scripts/soak_graph.py --minutes 10 --out out/soak``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
NOMINAL_S = 0.04
#: Loop gap: a multiple of the control period keeps the replayed steps on the frame grid
#: (stamps of frames k ≡ 0 mod 2) and > 3·dt makes each pass an episode.
LOOP_GAP_S = 0.24
SAMPLE_PERIOD_S = 5.0
MAX_RSS_GROWTH = 0.05
MAX_MEAN_ERROR = 0.01
MAX_P99_FACTOR = 1.5
NODES = ("camera_blob_tracker", "state_estimator", "latent_inference", "mppi_planner")
REPLAYED = ["/camera/image_raw", "/camera/camera_info", "/cmd_applied"]


def render_bag(path: Path, seconds: float, width: int, height: int) -> Path:
    """A sim drive around a 0.5 m circle on the radial field, camera at 50 fps, as a bag:
    /camera/image_raw and /camera/camera_info per frame, /cmd_applied per step (log time =
    sim stamp)."""
    from adnode_ros.data.bag_io import BagWriter
    from adnode_ros.node_support import rclpy_messages as conv
    from adnode_ros.sim.session import SimBridgeSettings, SimSession
    from rclpy.serialization import serialize_message

    settings = SimBridgeSettings(camera_width=width, camera_height=height, field="radial",
                                 initial_state=(0.0, -0.5, 0.0, 0.0, 0.0, 0.0),
                                 mode="realtime")
    session = SimSession(settings)
    spec = session.spec
    out = session.start()
    steps = int(seconds / spec.dt)
    with BagWriter(path, robot="diffdrive", split_duration_s=5.0) as bag:
        bag.add_connection("/camera/image_raw", "sensor_msgs/msg/Image")
        bag.add_connection("/camera/camera_info", "sensor_msgs/msg/CameraInfo")
        bag.add_connection("/cmd_applied", "geometry_msgs/msg/TwistStamped")
        info = session.sim.camera_info()

        def frames(step_out) -> None:
            for frame in step_out.frames:
                bag.write_cdr("/camera/camera_info", frame.stamp_ns,
                              serialize_message(conv.camera_info(info, frame.stamp_ns)))
                bag.write_cdr("/camera/image_raw", frame.stamp_ns,
                              serialize_message(conv.image_bgr8(frame.image, frame.stamp_ns)))

        frames(out)
        for j in range(steps):
            x, y, theta = out.state[:3]
            phi = math.atan2(y, x) + 0.6
            err = (math.atan2(0.5 * math.sin(phi) - y, 0.5 * math.cos(phi) - x) - theta
                   + math.pi) % (2 * math.pi) - math.pi
            action = np.array([0.3 + 0.1 * math.sin(j / 40), float(np.clip(1.5 * err, -1, 1))])
            applied, out = session.advance(action)
            bag.write_cdr("/cmd_applied", applied.stamp_ns, serialize_message(
                conv.twist_stamped(spec, applied.action, applied.stamp_ns)))
            frames(out)
    session.sim.close()
    return path


def proc_sample(pid: int) -> tuple[int, int]:
    """(RSS in bytes, user + system CPU ticks) of a process, from /proc."""
    rss = 0
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            rss = int(line.split()[1]) * 1024
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return rss, int(fields[11]) + int(fields[12])


class Probe:
    """Records the planner's per-step diagnostics: (wall s, stamp ns, source)."""

    def __init__(self) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import Twist
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        qos = QoSProfile(depth=200, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE)
        self.node = rclpy.create_node("soak_probe")
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(self.node)
        self.steps: list[tuple[float, int, str]] = []
        self.commands = 0
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, qos)
        self.node.create_subscription(Twist, "/cmd_vel", self._on_cmd, qos)

    def _on_cmd(self, _msg) -> None:
        self.commands += 1

    def _on_diag(self, msg) -> None:
        now = time.monotonic()
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name == "mppi_planner" and "stamp_ns" in values:
                self.steps.append((now, int(values["stamp_ns"]), values["source"]))

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.005)


def period_stats(steps: list[tuple[float, int, str]], start: float, minutes: int) -> dict:
    """Per-minute mean / p99 of the control period (ms), seam periods skipped."""
    t = np.array([s[0] for s in steps])
    stamps = np.array([s[1] for s in steps])
    periods, stamp_gaps, ends = np.diff(t), np.diff(stamps), t[1:]
    seam = stamp_gaps > 3 * round(NOMINAL_S * 1e9)
    out = []
    for m in range(minutes):
        sel = (~seam) & (ends >= start + 60 * m) & (ends < start + 60 * (m + 1))
        p = periods[sel]
        out.append({"minute": m + 1, "periods": int(p.size), "seams_skipped":
                    int(np.sum(seam & (ends >= start + 60 * m) & (ends < start + 60 * (m + 1)))),
                    "mean_ms": float(1e3 * p.mean()) if p.size else math.nan,
                    "p99_ms": float(1e3 * np.percentile(p, 99)) if p.size else math.nan,
                    "max_ms": float(1e3 * p.max()) if p.size else math.nan})
    return {"per_minute": out, "stamp_steps_off_grid": int(np.sum(~seam & (stamp_gaps !=
                                                                       round(NOMINAL_S * 1e9))))}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=int, default=10)
    parser.add_argument("--out", default="out/soak")
    parser.add_argument("--bag", help="pre-rendered bag to replay (default: render one)")
    parser.add_argument("--bag-seconds", type=float, default=24.0, help="<= 30")
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--model", default=str(REPO / "models/diffdrive/adnode_p2"))
    parser.add_argument("--separate", action="store_true",
                        help="one process per node (default: the four nodes in one node "
                        "container, as adnode graph runs them)")
    args = parser.parse_args()
    if not 0 < args.bag_seconds <= 30 or args.minutes < 2:
        parser.error("--bag-seconds must be in (0, 30] and --minutes >= 2")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(201, 232)))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    bag = Path(args.bag) if args.bag else out / "replay_bag"
    if not bag.exists():
        began = time.monotonic()
        render_bag(bag, args.bag_seconds, args.width, args.height)
        print(f"rendered {bag} ({args.bag_seconds:g} s at {args.width}x{args.height}) in "
              f"{time.monotonic() - began:.0f} s", flush=True)

    import rclpy
    from adnode_ros.graph import config_dir, graph_env, stop_graph
    from adnode_ros.launching import CONTAINER, NodeProcess

    env = graph_env({"ROS_DOMAIN_ID": os.environ["ROS_DOMAIN_ID"]})
    os.environ.update(env)
    cfg = config_dir()
    files = {"camera_blob_tracker": ["camera_blob_tracker.yaml"],
             "state_estimator": ["state_estimator.yaml"],
             "latent_inference": ["latent_inference.yaml"],
             "mppi_planner": ["mppi_diffdrive_goal.yaml", "mppi_planner_diffdrive.yaml"]}
    params = {"latent_inference": {"model_path": args.model},
              "mppi_planner": {"model_path": args.model, "mode": "realtime",
                               "publish_planned_path": False}}
    logs = out / "logs"
    logs.mkdir(exist_ok=True)
    rclpy.init()
    probe = Probe()
    nodes = [(n, {"use_sim_time": True, **params.get(n, {})}, [cfg / f for f in files[n]])
             for n in NODES]
    procs = [NodeProcess(n, p, log_dir=logs, env=env, params_file=f) for n, p, f in nodes] \
        if args.separate else [NodeProcess(CONTAINER, log_dir=logs, env=env, composed=nodes)]
    procs.append(NodeProcess("bag_player", {
        "bag": str(bag), "topics": REPLAYED, "loop": True, "loop_gap_s": LOOP_GAP_S,
        "clock": True, "wait_for_subscribers_s": 60.0, "start_delay_s": 1.0,
        "queue_depth": 10}, log_dir=logs, env=env))
    samples: dict[str, list[tuple[float, int, int]]] = {p.node: [] for p in procs}
    tick = os.sysconf("SC_CLK_TCK")
    status = "ok"
    try:
        # wait for the planner's first step, then soak
        deadline = time.monotonic() + 180.0
        while not probe.steps and time.monotonic() < deadline:
            probe.spin_for(0.5)
            if dead := [p.node for p in procs if p.proc.poll() is not None]:
                raise RuntimeError(f"{dead} exited during start-up; logs in {logs}")
        if not probe.steps:
            raise RuntimeError(f"no planner step in 180 s; logs in {logs}")
        start = time.monotonic()
        print(f"soaking for {args.minutes} min (logs {logs})", flush=True)
        next_sample = start
        while time.monotonic() < start + 60 * args.minutes:
            if time.monotonic() >= next_sample:
                for p in procs:
                    samples[p.node].append((time.monotonic() - start, *proc_sample(p.proc.pid)))
                next_sample += SAMPLE_PERIOD_S
            probe.spin_for(0.2)
            if dead := [p.node for p in procs if p.proc.poll() is not None]:
                raise RuntimeError(f"{dead} exited during the soak; logs in {logs}")
        for p in procs:
            samples[p.node].append((time.monotonic() - start, *proc_sample(p.proc.pid)))
    except RuntimeError as exc:
        status = str(exc)
    finally:
        codes = stop_graph(procs)
        probe.node.destroy_node()
        rclpy.try_shutdown()
    if status != "ok":
        print(f"soak failed: {status}")
        return 1

    report: dict = {"minutes": args.minutes, "bag": str(bag), "bag_seconds": args.bag_seconds,
                    "camera": f"{args.width}x{args.height}@50fps", "nominal_ms": 1e3 * NOMINAL_S,
                    "machine": {"cpus": os.cpu_count(), "load_avg_at_end": os.getloadavg()},
                    "exit_codes": codes, "planner_steps": len(probe.steps),
                    "commands": probe.commands, "processes": {}}
    soak_steps = [s for s in probe.steps if s[0] >= start]
    report["sources"] = {src: sum(1 for s in soak_steps if s[2] == src)
                         for src in sorted({s[2] for s in soak_steps})}
    report.update(period_stats(soak_steps, start, args.minutes))
    checks = {}
    for name, rows in samples.items():
        after_1 = next(r for r in rows if r[0] >= 60.0)
        rss_1, rss_end = after_1[1], rows[-1][1]
        cpu = (rows[-1][2] - rows[0][2]) / tick / (rows[-1][0] - rows[0][0])
        growth = (rss_end - rss_1) / rss_1
        report["processes"][name] = {"rss_mb_after_1_min": rss_1 / 2**20,
                                     "rss_mb_end": rss_end / 2**20,
                                     "rss_growth_pct": 100 * growth,
                                     "rss_mb_max": max(r[1] for r in rows) / 2**20,
                                     "cpu_pct_of_one_core": 100 * cpu}
        checks[f"{name} RSS growth < 5 %"] = growth < MAX_RSS_GROWTH
    for row in report["per_minute"]:
        checks[f"minute {row['minute']} mean within 1 %"] = \
            abs(row["mean_ms"] / (1e3 * NOMINAL_S) - 1) <= MAX_MEAN_ERROR
        checks[f"minute {row['minute']} p99 <= 1.5 x"] = \
            row["p99_ms"] <= MAX_P99_FACTOR * 1e3 * NOMINAL_S
    checks["every node exited 0"] = all(c == 0 for c in codes.values())
    report["checks"] = checks
    report["passed"] = all(checks.values())
    (out / "soak.json").write_text(json.dumps(report, indent=2) + "\n")
    lines = [(f"# Soak: {args.minutes} min realtime, {report['camera']} replayed from a "
             f"{args.bag_seconds:g} s bag (loop), {os.cpu_count()} CPUs, load average at the "
             f"end {report['machine']['load_avg_at_end'][0]:.1f}"), "",
             "| minute | periods | seams skipped | mean (ms) | p99 (ms) | max (ms) |",
             "|---|---|---|---|---|---|"]
    lines += [f"| {r['minute']} | {r['periods']} | {r['seams_skipped']} | {r['mean_ms']:.2f} | "
              f"{r['p99_ms']:.2f} | {r['max_ms']:.1f} |" for r in report["per_minute"]]
    lines += ["", ("| process | RSS after 1 min (MB) | RSS at end (MB) | growth | CPU (% of a "
              "core) |"), "|---|---|---|---|---|"]
    lines += [f"| {n} | {p['rss_mb_after_1_min']:.1f} | {p['rss_mb_end']:.1f} | "
              f"{p['rss_growth_pct']:+.2f} % | {p['cpu_pct_of_one_core']:.1f} |"
              for n, p in report["processes"].items()]
    lines += ["", (f"planner steps {len(soak_steps)} ({report['sources']}), steps off the 40 ms "
              f"stamp grid {report['stamp_steps_off_grid']}; exit codes {codes}"), "",
              "checks: " + ", ".join(f"{k}: {'pass' if v else 'FAIL'}" for k, v in checks.items())]
    (out / "soak.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0 if report["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
