"""``adnode bench graph``: frame → /robot/planned_path latency through the node graph.

For each profile (diff-drive: 50 fps camera, 25 Hz control, planner in lock-step; Sphero:
60 fps, 15 Hz, planner in realtime mode as in the sphero graph) the bench

1. pre-renders a bag (once, cached under ``--work``): the simulator driven to random waypoints
   inside the arena, every camera frame (/camera/image_raw bgr8 + /camera/camera_info) and the
   applied action of every step (/cmd_applied, stamped with its state's stamp), so rendering
   does not compete for the cores while the graph runs and the latent's history fills;
2. starts camera_blob_tracker, state_estimator, latent_inference and mppi_planner in one node
   container (their graph's params files, ``use_sim_time``) and the probe
   (``nodes/graph_bench_probe.py``), which replays the bag through the real ``bag_player``
   node (with /clock) and records the wall time each frame is published and each
   /robot/planned_path is received, plus every node's /diagnostics;
3. reports, per profile, latency = receipt of the path stamped s − publication of the frame
   stamped s over every control frame from the first path on (one without a path of its own:
   until the next path arrives), p50 / p99, the max and the stalls (> 100 ms) after the first
   second, how many control frames got a path of their own, each node's processing time (from its diagnostics) and its CPU share (its
   process's CPU time over the playing time, from /proc).

With ``--split`` every profile also runs as the graph split over two hosts
(``adnode graph --part``) does, on this one host: the robot part's nodes (tracker, estimator,
and the probe's bag_player standing in for the camera) on the graph's profile (shared memory
among them), latent_inference and mppi_planner on config/fastdds_udp_loopback.xml (no shared
memory: everything between the parts goes through UDP, as between hosts, over loopback). The
table gives the split rows beside the single-host ones and the ratio split / single of the
median and p99 latency, measured in the same run.

The pipeline runs as the graphs run it: in one node container (nodes/node_container.py: the
four nodes in one process on the events executor, their parameters unchanged). With
``--separate`` every profile also runs with one process per node (``adnode graph
--separate``); the table gives separate / composed of the median and p99, same run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from adnode_ros.bench.common import machine_line, median, p99, table
from adnode_ros.bench.graph_view import (
    connect_viewer,
    start_view,
    view_overrides,
    view_report,
)
from adnode_ros.data.bag_io import BagWriter
from adnode_ros.data.messages import (
    CAMERA_INFO,
    CMD_APPLIED_TOPIC,
    IMAGE,
    TWIST_STAMPED,
    action_to_twist_stamped,
    camera_info_to_msg,
    image_to_msg,
    jazzy_typestore,
)
from adnode_ros.graph import (
    FASTDDS_PROFILE_ENV,
    FASTDDS_UDP_LOOPBACK_PROFILE,
    GRAPHS,
    config_dir,
    graph_env,
    node_part,
)
from adnode_ros.launching import CONTAINER, NodeProcess, node_processes
from adnode_ros.robots import get_robot
from adnode_ros.settings import setting
from adnode_ros.stamps import NS_PER_S
from adnode_ros.viewer.client import free_port

IMAGE_TOPIC, INFO_TOPIC = "/camera/image_raw", "/camera/camera_info"
#: The nodes between the camera and the plan, in pipeline order.
PIPELINE = ("camera_blob_tracker", "state_estimator", "latent_inference", "mppi_planner")
PROBE = "graph_bench_probe"
#: Frame → command budget of issue 8 on top of the planner step, ms.
BUDGET_MS = 20.0
#: A frame whose path comes later than this is a stall, ms.
STALL_MS = 100.0
#: The first seconds of playback (discovery, first allocations) left out of max and stalls.
STARTUP_S = 1.0


@dataclass(frozen=True)
class Profile:
    """One graph configuration: simulator robot, camera rate and planner mode."""

    name: str
    robot: str
    fps: float
    frames_per_step: int
    planner_mode: str
    graph: str

    @property
    def control_dt_s(self) -> float:
        return self.frames_per_step / self.fps


PROFILES = {
    "diffdrive": Profile("diffdrive", "diffdrive", 50.0, 2, "realtime", "sim_diffdrive"),
    "sphero": Profile("sphero", "sphero", 60.0, 4, "realtime", "sphero"),
}


@dataclass(frozen=True)
class GraphProbeSettings:
    """Parameters of the ``graph_bench_probe`` node."""

    bag: str = setting("", "the pre-rendered bag to replay through bag_player (required)")
    output: str = setting("", "JSON file for the recorded times and diagnostics (required)")
    rate: float = setting(1.0, "bag_player playback speed factor")
    startup_timeout_s: float = setting(180.0, "wait this long (wall s) for the pipeline's "
                                       "publishers before giving up")
    start_delay_s: float = setting(2.0, "after the pipeline is up, wait this long before "
                                   "playing (wall s)")
    settle_s: float = setting(3.0, "after the bag, keep listening this long (wall s)")

    def __post_init__(self) -> None:
        if not self.bag or not self.output:
            raise ValueError("bag and output must be set")
        if not self.rate > 0 or min(self.startup_timeout_s, self.start_delay_s,
                                      self.settle_s) < 0:
            raise ValueError("rate must be > 0 and the waits >= 0")


# -- the pre-rendered bag -------------------------------------------------------------------
def _heading(robot: str, state: np.ndarray) -> float:
    if robot == "sphero":
        return math.atan2(state[3], state[2])
    return float(state[2])


def waypoint_action(robot: str, state: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Drive toward ``target`` (x, y): forward at 0.35 of full speed, turn ∝ heading error."""
    spec = get_robot(robot)
    err = math.atan2(target[1] - state[1], target[0] - state[0]) - _heading(robot, state)
    err = (err + math.pi) % (2 * math.pi) - math.pi
    turn = float(np.clip(1.5 * err, -1.0, 1.0)) * spec.action_high[1]
    return np.array([0.35 * spec.action_high[0] * max(math.cos(err), 0.2), turn])


def render_bag(profile: Profile, out: Path, steps: int, seed: int) -> Path:
    """Write the replay bag (module docstring) of ``steps`` control steps to ``out``."""
    from adnode_ros.sim.session import SimBridgeSettings, SimSession

    settings = SimBridgeSettings(robot=profile.robot, camera_fps=profile.fps, seed=seed)
    session = SimSession(settings)
    if session.frames_per_step != profile.frames_per_step:
        raise ValueError(f"{profile.name}: the simulator renders {session.frames_per_step} "
                         f"frames per step, the profile expects {profile.frames_per_step}")
    spec = session.spec
    ts = jazzy_typestore()
    info = session.sim.camera_info()
    rng = np.random.default_rng(seed)
    tmp = out.with_name(out.name + ".partial")
    if tmp.exists():
        import shutil
        shutil.rmtree(tmp)
    with BagWriter(tmp, robot=profile.robot) as bag:
        bag.add_connection(IMAGE_TOPIC, IMAGE)
        bag.add_connection(INFO_TOPIC, CAMERA_INFO)
        bag.add_connection(CMD_APPLIED_TOPIC, TWIST_STAMPED)
        current = session.start()
        target = rng.uniform(-0.5, 0.5, 2)
        for _ in range(steps):
            for frame in current.frames:
                _write_frame(bag, ts, info, frame.stamp_ns, frame.image)
            if np.hypot(*(target - current.state[:2])) < 0.1:
                target = rng.uniform(-0.5, 0.5, 2)
            applied, nxt = session.advance(waypoint_action(profile.robot, current.state, target))
            # the bridge publishes the applied action when it advances: just before the next
            # state's frames
            log_ns = current.stamp_ns + round(profile.control_dt_s * NS_PER_S) - 1000
            bag.write(CMD_APPLIED_TOPIC, log_ns, action_to_twist_stamped(
                spec, applied.action, applied.stamp_ns, typestore=ts))
            current = nxt
        for frame in current.frames:
            _write_frame(bag, ts, info, frame.stamp_ns, frame.image)
    tmp.rename(out)
    return out


def _write_frame(bag: BagWriter, ts, info: dict, stamp_ns: int, image: np.ndarray) -> None:
    bag.write(INFO_TOPIC, stamp_ns, camera_info_to_msg(info, stamp_ns, ts))
    bag.write(IMAGE_TOPIC, stamp_ns, image_to_msg(image, stamp_ns, ts))


# -- running the graph ----------------------------------------------------------------------
def node_params(profile: Profile, overrides: dict[str, dict]) -> dict[str, tuple[list, dict]]:
    """Per pipeline node: (params files, parameters) as the profile's graph has them, with
    ``use_sim_time`` (the player publishes /clock) and the profile's rates."""
    nodes = {n.executable: n for n in GRAPHS[profile.graph]}
    out = {}
    for name in PIPELINE:
        node = nodes[name]
        params = {**node.params, "use_sim_time": True, **overrides.get(name, {})}
        if name == "state_estimator":
            params.update(mode="stamp", fps=profile.fps, control_dt_s=profile.control_dt_s)
        if name == "mppi_planner":
            params["mode"] = profile.planner_mode
        out[name] = ([config_dir() / f for f in node.params_files], params)
    return out


def cpu_seconds(pid: int) -> float:
    """utime + stime of process ``pid`` from /proc (s); NaN when unreadable."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def split_env() -> dict[str, str]:
    """The planner part's environment in a split run on one host: UDPv4 on loopback, no shared
    memory (SUBNET: with LOCALHOST rmw_fastrtps would add shared memory; see the profile)."""
    return {**graph_env(), FASTDDS_PROFILE_ENV: str(config_dir() / FASTDDS_UDP_LOOPBACK_PROFILE),
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}


def shm_segments(pid: int) -> int:
    """How many Fast DDS shared-memory segments process ``pid`` maps (-1: unreadable)."""
    try:
        maps = Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return -1
    return sum("/dev/shm/fastrtps_" in line for line in maps.splitlines())


def pipeline_processes(profile: Profile, overrides: dict[str, dict], log_dir: Path,
                       env: dict[str, str], split: bool, compose: bool) -> list[NodeProcess]:
    """The pipeline's nodes as processes: one each, or with ``compose`` one node container
    (``split``: one per graph part, each with its part's environment)."""
    parts: dict[str, list] = {}
    for name, (files, params) in node_params(profile, overrides).items():
        parts.setdefault(node_part(name) if split else "pipeline", []).append(
            (name, params, files))
    return [proc for part, nodes in parts.items() for proc in node_processes(
        nodes, log_dir, split_env() if part == "planner" else env, compose,
        container=f"{CONTAINER}_{part}")]


def run_profile(profile: Profile, bag: Path, work: Path, rate: float,
                overrides: dict[str, dict], timeout_s: float, split: bool = False,
                view_port: int | None = None, tag: str = "", compose: bool = True) -> dict:
    """Run the pipeline and the probe over ``bag``; the probe's record plus CPU shares. With
    ``split`` the planner part's nodes talk to the rest over UDP only (module docstring); with
    ``view_port`` the live view runs too, the planner publishes its rollout markers and a
    Foxglove protocol client stays connected, subscribed to every channel
    (bench/graph_view.py). ``tag`` names the run's logs and record."""
    tag = tag or profile.name + ("_split" if split else "")
    log_dir = work / f"logs_{tag}"
    log_dir.mkdir(parents=True, exist_ok=True)
    output = work / f"probe_{tag}.json"
    marker = Path(str(output) + ".playing")
    for path in (output, marker):
        path.unlink(missing_ok=True)
    env = graph_env()
    procs: list[NodeProcess] = []
    viewer = None
    if view_port is not None:
        overrides = view_overrides(overrides)
    try:
        procs += pipeline_processes(profile, overrides, log_dir, env, split, compose)
        if view_port is not None:
            procs.append(start_view(profile.graph, view_port, log_dir, env))
            viewer = connect_viewer(view_port)
        probe = NodeProcess(PROBE, {"bag": str(bag), "output": str(output), "rate": rate},
                            log_dir=log_dir, env=env)
        deadline = time.monotonic() + timeout_s
        while not marker.exists():
            _check_alive(procs + [probe], log_dir, deadline)
            time.sleep(0.05)
        start_wall = time.monotonic()
        start_cpu = {p.node: cpu_seconds(p.proc.pid) for p in procs}
        while probe.proc.poll() is None:
            _check_alive(procs, log_dir, deadline)
            time.sleep(0.05)
        end_cpu = {p.node: cpu_seconds(p.proc.pid) for p in procs}
        wall = time.monotonic() - start_wall
        shm = {p.node: shm_segments(p.proc.pid) for p in procs}
        if probe.proc.returncode != 0 or not output.exists():
            raise RuntimeError(f"{PROBE} exited with {probe.proc.returncode}; see "
                               f"{log_dir / (PROBE + '.log')}")
    finally:
        view_counts = viewer.counts() if viewer is not None else None
        if viewer is not None:
            viewer.close()
        for p in procs:
            p.stop()
    record = json.loads(output.read_text())
    if view_counts is not None:
        record["view_messages"] = view_counts   # what the connected client received
    record["cpu_share"] = {n: (end_cpu[n] - start_cpu[n]) / wall for n in start_cpu}
    record["shm_segments"] = shm   # Fast DDS shared-memory segments each node maps
    output.write_text(json.dumps(record))
    record["cpu_share"][PROBE + " (bag_player)"] = record["probe_cpu_s"] / record["probe_wall_s"]
    return record


def _check_alive(procs: list[NodeProcess], log_dir: Path, deadline: float) -> None:
    for p in procs:
        if p.proc.poll() is not None:
            raise RuntimeError(f"{p.node} exited with {p.proc.returncode} before the bench "
                               f"ended; see {log_dir / (p.node + '.log')}")
    if time.monotonic() > deadline:
        raise RuntimeError(f"the graph did not finish within the timeout; logs in {log_dir}")


# -- the report -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Latencies:
    """Frame → path latencies of one run (:func:`latencies_ms`).

    Attributes:
        ms: per control frame from the first path's on (the frames before it are the
            planner's warm-up, answered without a path by design) up to the last path's, the
            wall ms from its publication to the receipt of its own path or, without one, of the
            next path (the command the robot then drives on), so dropped frames cannot lower
            the percentiles.
        late_ms: those of ``ms`` published after the first :data:`STARTUP_S` s of playback
            (the max and the stall count leave out the start-up).
        planned: control frames that got a path of their own.  control: control frames
            published.
    """

    ms: np.ndarray
    late_ms: np.ndarray
    planned: int
    control: int

    @property
    def stalls(self) -> int:
        """Frames after the start-up whose latency exceeds :data:`STALL_MS`."""
        return int(np.sum(self.late_ms > STALL_MS))


def latencies_ms(profile: Profile, record: dict) -> Latencies:
    """The run's frame → path latencies (:class:`Latencies`)."""
    frames = {int(s): t for s, t in record["frames"]}
    paths: dict[int, float] = {}
    for s, t in record["paths"]:
        paths.setdefault(int(s), t)  # the first path for a stamp
    control = sorted(s for s in frames
                     if round(s * profile.fps / NS_PER_S) % profile.frames_per_step == 0)
    stamps = sorted(paths)
    first = min(frames.values()) if frames else 0.0
    lat, late = [], []
    for s in control:
        later = int(np.searchsorted(stamps, s))   # its own path, else the next one
        if not stamps or s < stamps[0] or later == len(stamps):
            continue
        lat.append(1e3 * (paths[stamps[later]] - frames[s]))
        if frames[s] - first >= STARTUP_S:
            late.append(lat[-1])
    return Latencies(np.asarray(lat), np.asarray(late), sum(1 for s in control if s in paths),
                     len(control))


def hop_latencies_ms(record: dict) -> dict[str, float]:
    """Median latency (ms) from the frame's publication to each hop's receipt by the probe,
    over the control steps that got a path."""
    frames = {int(s): t for s, t in record["frames"]}
    planned = {int(s) for s, _ in record["paths"]}
    out = {}
    for topic, arrivals in [*record.get("hops", {}).items(), ("/robot/planned_path",
                                                              record["paths"])]:
        first: dict[int, float] = {}
        for s, t in arrivals:
            first.setdefault(int(s), t)
        lat = [1e3 * (t - frames[s]) for s, t in first.items() if s in frames and s in planned]
        out[topic] = median(lat) if lat else float("nan")
    return out


def node_timing(record: dict) -> dict[str, str]:
    """Each node's own processing time from its /diagnostics, as text."""
    diag = record["diagnostics"]
    out = {}
    planner = [float(v["compute_ms"]) for v in diag.get("mppi_planner", [])
               if "compute_ms" in v and v.get("source") == "plan"]
    if planner:
        out["mppi_planner"] = (f"plan step p50 {median(planner):.2f} / p99 {p99(planner):.2f} ms "
                               f"({len(planner)} steps)")
    for node, key in (("latent_inference", "odom_callback"), ("camera_blob_tracker", "callback"),
                      ("state_estimator", "callback")):
        summaries = [v for v in diag.get(node, []) if f"{key}_mean_ms" in v]
        if summaries:
            means = [float(v[f"{key}_mean_ms"]) for v in summaries]
            peak = max(float(v[f"{key}_max_ms"]) for v in summaries)
            out[node] = f"callback mean {np.mean(means):.2f} / max {peak:.2f} ms"
            tracking = [float(v["track_mean_ms"]) for v in summaries if "track_mean_ms" in v]
            if tracking:   # the tracker's own work inside its callback
                out[node] += f" (tracking mean {np.mean(tracking):.2f} ms)"
    return out


#: A run's label in the report: "" (the graph on one host, as it runs), "split" (``--split``),
#: "separate" (``--separate``), "pair K" / "pair K view" (``--view``'s alternated pairs).
SPLIT, SEPARATE = "split", "separate"


def variant_ratios(results: list[tuple[Profile, str, dict]], variant: str) -> list[list[str]]:
    """Per profile run both ways: ``variant`` / the plain run of the p50 and p99 latency."""
    lat = {(p.name, label): latencies_ms(p, rec).ms for p, label, rec in results}
    rows = []
    for (name, label), variant_lat in lat.items():
        single = lat.get((name, ""))
        if label == variant and single is not None and len(single) and len(variant_lat):
            rows.append([name, *(f"{f(variant_lat) / f(single):.2f}" for f in (median, p99))])
    return rows


def view_section(results: list[tuple[Profile, str, dict]]) -> list[str]:
    """The ``--view`` pairs' section of the report (empty without them)."""
    lat = {(p.name, label): latencies_ms(p, rec).ms for p, label, rec in results}
    pairs = [(name, lat[(name, label)], lat[(name, f"{label} view")])
             for (name, label) in lat if label.startswith("pair ") and
             not label.endswith(" view") and (name, f"{label} view") in lat]
    received = [(f"{p.name} {label}", rec.get("view_messages", {}))
                for p, label, rec in results if label.endswith(" view")]
    return view_report(pairs, received) if pairs else []


def report(results: list[tuple[Profile, str, dict]], header: str) -> str:
    rows, node_rows, hop_rows = [], [], []
    for profile, label, rec in results:
        got = latencies_ms(profile, rec)
        lat = got.ms
        name = f"{profile.name} {label}".strip()
        plan = [float(v["compute_ms"]) for v in rec["diagnostics"].get("mppi_planner", [])
                if "compute_ms" in v and v.get("source") == "plan"]
        step_ms = median(plan) if plan else float("nan")
        bound = BUDGET_MS + step_ms
        verdict = "—" if not len(lat) else ("met" if p99(lat) <= bound else "MISSED")
        rows.append([name, f"{profile.fps:g}", f"{1 / profile.control_dt_s:g}",
                     f"{got.planned} / {got.control}",
                     *(f"{f(lat):.1f}" if len(lat) else "—" for f in (median, p99)),
                     f"{np.max(got.late_ms):.1f}" if len(got.late_ms) else "—",
                     f"{got.stalls}", f"{step_ms:.2f}", f"{bound:.1f}", verdict])
        hops = hop_latencies_ms(rec)
        hop_rows.append([name, *(f"{hops.get(t, float('nan')):.1f}"
                                         for t in ("/robot/pose", "/robot/odom", "/robot/latent",
                                                   "/robot/planned_path"))])
        timing = node_timing(rec)
        for node, share in rec["cpu_share"].items():
            node_rows.append([name, node, timing.get(node, "—"), f"{100 * share:.0f}%"])
        for node in (n for n in PIPELINE if n not in rec["cpu_share"] and n in timing):
            node_rows.append([name, node, timing[node], "in the container"])
    ratios = variant_ratios(results, SPLIT)
    split_lines = ["", "The graph split over two hosts (``--split``: latent_inference and "
                   "mppi_planner over UDP on loopback, no shared memory; the camera pipeline "
                   "on shared memory) against the single-host graph, same run:", "",
                   table(["profile", "split / single p50", "split / single p99"], ratios)] \
        if ratios else []
    separate = variant_ratios(results, SEPARATE)
    if separate:
        split_lines += ["", "The pipeline in one node container (the graphs' default: tracker, "
                        "estimator, latent and planner in one process on the events executor) "
                        "against one process per node (``--separate``), same run:", "",
                        table(["profile", "separate / composed p50",
                               "separate / composed p99"], separate)]
    return "\n".join([
        header, "",
        "Frame → /robot/planned_path (bag_player publishes the frame stamped s → the bench "
        "receives the path stamped s; a control frame without a path of its own counts "
        f"with the next path's arrival), wall ms, over the control frames from the first "
        f"path on (before it: the planner's warm-up); max and stalls (> {STALL_MS:g} ms) "
        f"after the first {STARTUP_S:g} s:", "",
        table(["profile", "fps", "control Hz", "steps with a path / control frames", "p50",
               "p99", f"max after {STARTUP_S:g} s", "stalls", "planner step p50",
               "target p99 ≤ 20 + step", ""], rows), "",
        "Where the latency builds up (median ms from the frame's publication to the probe's "
        "receipt of each message of that stamp):", "",
        table(["profile", "/robot/pose (tracker)", "/robot/odom (estimator)",
               "/robot/latent (latent)", "/robot/planned_path (planner)"], hop_rows), "",
        "Per node (processing time from its /diagnostics; CPU share = CPU time / playing time, "
        "100% = one core):", "",
        table(["profile", "node", "processing", "CPU share"], node_rows), *split_lines,
        *view_section(results)])


def _labels(args: argparse.Namespace) -> list[str]:
    """The runs of each profile: one host (and split), or ``--view``'s alternated pairs."""
    if args.view:
        return [f"pair {k}{v}" for k in range(1, args.view + 1) for v in ("", " view")]
    return [""] + ([SPLIT] if args.split else []) + ([SEPARATE] if args.separate else [])


def run(args: argparse.Namespace) -> int:
    """``adnode bench graph``."""
    if args.steps < 10:
        raise ValueError("--steps must be >= 10")
    if args.view and (args.split or args.separate):
        raise ValueError("--view and --split / --separate are separate comparisons: run them "
                         "one by one")
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    overrides: dict[str, dict] = {}
    if args.threads:
        overrides = {"latent_inference": {"threads": args.threads},
                     "mppi_planner": {"threads": args.threads}}
    if args.samples:
        overrides.setdefault("mppi_planner", {})["num_samples"] = args.samples
    results = []
    for name in args.profiles:
        profile = PROFILES[name]
        bag = work / f"frames_{name}_{args.steps}_seed{args.seed}"
        if not bag.exists():
            print(f"  {name}: rendering {args.steps} control steps of frames into {bag} …",
                  flush=True)
            render_bag(profile, bag, args.steps, args.seed)
        for label in _labels(args):
            print(f"  {name}: running the graph {label or 'on one host'} …", flush=True)
            port = free_port() if label.endswith(" view") else None
            tag = f"{name}_{label.replace(' ', '_')}" if label else name
            results.append((profile, label, run_profile(profile, bag, work, args.rate,
                                                        overrides, args.timeout,
                                                        label == SPLIT, port, tag,
                                                        compose=label != SEPARATE)))
    header = (f"adnode bench graph: {machine_line()} (this process; latent_inference and "
              f"mppi_planner: {args.threads or 'their files'} torch thread(s)); {args.steps} "
              f"control steps per profile, bag_player rate {args.rate:g}"
              + ("; each profile on one host, then split" if args.split else "")
              + ("; each profile composed, then one process per node" if args.separate
                 else "")
              + (f"; {args.view} alternated pairs without / with the live view"
                 if args.view else ""))
    print(report(results, header))
    return 0
