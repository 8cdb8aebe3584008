"""The node graphs ``adnode graph`` starts and the launch files describe: which executables,
with which params files from ``config/`` and which parameter overrides.

``adnode graph <name>`` is what ``ros2 launch adnode_ros <name>.launch.py`` does on a full ROS 2
install (the PyPI wheels have no launch system): every node runs as its own process in its own
process group (launching.py). As with launch, a node that exits is reported (name, exit code,
the last lines of its log) and the others keep running; ``respawn`` restarts it after
``respawn_delay_s`` (launch's ``respawn=True``), ``exit_on_node_exit`` stops the graph instead.
Ctrl-C (or SIGTERM) stops the graph: SIGINT to every node but the recorder, and once they have
exited, to the recorder, so the bag holds everything the others published. The launch files in
``launch/`` read :data:`GRAPHS`, so both start the same graph.

``sim_diffdrive`` and the Sphero graphs (``sphero`` on hardware, ``sim_sphero`` on the stand-in)
have two drivers of ``/cmd_vel``: ``random`` (data collection: random_driver) and ``mppi``
(latent_inference + mppi_planner over a trained model); ``driver`` picks one (default
:data:`DEFAULT_DRIVERS`). When the graph records, its sim_bridge waits for the recorder
(``wait_for_recorder``), so the first message of every topic is in the bag.

A graph with a planner splits into two parts (:data:`PARTS`) for two hosts: ``robot`` (the
simulator or the robot's drivers, the camera pipeline, the recorder) and ``planner``
(latent_inference and mppi_planner). Each part is started on its own host; DDS joins them
(README "Running the graph on two machines"). The planner part subscribes to no camera topic,
so the frames stay on the robot's host; what crosses is :data:`CROSSING_TOPICS`.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from adnode_ros.launching import NodeProcess, node_processes
from adnode_ros.settings import package_config_dir, read_ros_params_file

PACKAGE = "adnode_ros"
#: The source tree's config/ (editable installs and the repository).
#: Wall seconds a stopped node gets to exit after SIGINT before SIGKILL.
STOP_TIMEOUT_S = 10.0
#: ... and the recorder, which writes out its queue and closes the last split.
RECORDER_STOP_TIMEOUT_S = 60.0
#: The executable stopped last (so it records what the others sent until they exit).
RECORDER = "bag_recorder"
#: Wall seconds ``--respawn`` waits before restarting a node that exited (launch's
#: respawn_delay).
RESPAWN_DELAY_S = 2.0
#: Lines of a node's log shown when it exits.
LOG_TAIL_LINES = 5
#: How often ``run_graph`` checks that every node is still running, s.
WATCH_PERIOD_S = 0.5
SIM_TIME = {"use_sim_time": True}
#: The Sphero BOLT's rates (docs/architecture.md "Rates"): a 60 fps camera, a command every 4
#: frames.
SPHERO_FPS = 60.0
SPHERO_DT_S = 4 / 60
#: What the sphero graph records (no simulator topics; the texture labels, the driver's
#: battery and the camera).
SPHERO_TOPICS = ["/robot/odom", "/robot/pose", "/cmd_applied", "/cmd_vel", "/sim/env_factors",
                 "/robot/latent", "/sphero/battery", "/camera/image_raw", "/camera/camera_info"]
#: The Sphero stand-in's graph: one texture layout for the bridge, the labeler and the random
#: driver, and what it records (no camera frames: the estimated and true states).
SIM_SPHERO_LAYOUT = "bare_table"
#: Episodes of the collection graph, each from a random start (as `adnode collect sphero`).
SIM_SPHERO_EPISODE_STEPS = 100
SIM_SPHERO_TOPICS = ["/clock", "/robot/odom", "/robot/pose", "/cmd_applied", "/cmd_vel",
                     "/sim/ground_truth", "/sim/env_factors", "/robot/latent"]
#: Who drives /cmd_vel in a graph with a choice (sim_diffdrive and the Sphero graphs):
#: random_driver (data collection) or latent_inference + mppi_planner (a trained model).
DRIVERS = ("random", "mppi")
DEFAULT_DRIVERS = {"sim_diffdrive": "mppi", "sphero": "random", "sim_sphero": "random"}
#: What the diff-drive graph records with the random driver: config/bag_recorder.yaml's topics
#: with the driver's /cmd_vel in place of the latent node's /robot/latent (the recorder waits
#: for a publisher of every topic it records).
DIFFDRIVE_TOPICS = ["/clock", "/robot/odom", "/robot/pose", "/cmd_applied", "/sim/ground_truth",
                    "/sim/env_factors", "/robot/latent", "/camera/image_raw",
                    "/camera/camera_info"]


def without_latent(topics: Sequence[str]) -> list[str]:
    """``topics`` as the random driver's graph records them: no /robot/latent (no latent node
    runs), /cmd_vel added."""
    return [t for t in topics if t != "/robot/latent"] + \
        ([] if "/cmd_vel" in topics else ["/cmd_vel"])
#: The Sphero graphs' planner: the MPPI preset (Table 4's goal task) and the node's own file.
SPHERO_PLANNER_FILES = ("mppi_sphero_goal.yaml", "mppi_planner_sphero.yaml")
#: Fast DDS profile with a shared-memory segment that holds camera frames (see the file).
FASTDDS_PROFILE = "fastdds_graph.xml"
FASTDDS_PROFILE_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
#: Fast DDS profile without shared memory, UDPv4 on 127.0.0.1 only: the two parts on one host
#: talking as they would between hosts (tests and ``adnode bench graph``; see the file).
FASTDDS_UDP_LOOPBACK_PROFILE = "fastdds_udp_loopback.xml"
#: The parts of a split graph: ``robot`` runs on the computer next to the robot, ``planner``
#: on the workstation. The planner part is these executables; the robot part is the rest.
PARTS = ("robot", "planner")
PLANNER_PART = ("latent_inference", "mppi_planner")
#: What crosses between the hosts of a split graph (diff-drive / Sphero: the camera topics
#: stay on the robot's host; nothing of the planner part subscribes to them).
CROSSING_TOPICS = ("/clock", "/robot/odom", "/cmd_applied", "/sim/env_factors",
                   "/robot/latent", "/cmd_vel", "/cmd", "/robot/planned_path", "/diagnostics")


@dataclass(frozen=True)
class GraphNode:
    """One node of a graph: its executable, params files (names in config/) and overrides."""

    executable: str
    params_files: tuple[str, ...]
    params: Mapping[str, Any] = field(default_factory=dict)
    #: Started only when the graph records a bag.
    recorder: bool = False
    #: Started only with this driver of /cmd_vel (:data:`DRIVERS`); "" = always.
    driver: str = ""


#: The bridge of a graph with a latent node holds its first state until that node's
#: subscriptions (/cmd_applied, /sim/env_factors) are matched: a lock-step step is published
#: once, and the latent history would lack step 0's pair (across hosts, discovery takes seconds).
#: A params file, so that yours (read after it) can name more nodes.
WAIT_FOR_LATENT = "sim_bridge_wait_for_latent.yaml"
BRIDGE_WAITS = ("latent_inference",)
#: The live view (``--view``, nodes/live_view.py): not part of any graph's tuple, added to the
#: graph (its robot part) on request; the planner then publishes its rollout markers.
VIEW_NODE = "live_view"
GRAPH_ROBOTS = {"sim_diffdrive": "diffdrive", "sim_quadrotor": "quadrotor", "sphero": "sphero",
                "sim_sphero": "sphero"}


def view_node(name: str, port: int, model_path: str = "") -> GraphNode:
    """The live view of graph ``name`` serving on ``port``, decoding the latent with the
    checkpoint at ``model_path`` (empty: no decoding)."""
    return GraphNode(VIEW_NODE, (), {"robot": GRAPH_ROBOTS[name], "port": port,
                                     "model_path": model_path})


def _latent_model(nodes: Sequence[GraphNode], overrides: Mapping[str, Mapping[str, Any]]
                  ) -> str:
    """The latent node's ``model_path`` (its override, else its params files), "" without."""
    latent = next((n for n in nodes if n.executable == "latent_inference"), None)
    if latent is None:
        return ""
    params: dict[str, Any] = {}
    for f in latent.params_files:
        params.update(read_ros_params_file(config_dir() / f, latent.executable))
    params.update(latent.params, **overrides.get(latent.executable, {}))
    return str(params.get("model_path", ""))

GRAPHS: dict[str, tuple[GraphNode, ...]] = {
    # Driver mppi (the default): the closed loop over models/diffdrive/adnode_p2. Driver
    # random: random_driver's data-collection actions (nominal + noise, held, kept inside the
    # arena), whose bag `adnode train diffdrive --state-topic /robot/odom` trains on.
    "sim_diffdrive": (
        GraphNode("sim_bridge", ("sim_bridge.yaml",), driver="random"),
        GraphNode("sim_bridge", ("sim_bridge.yaml", WAIT_FOR_LATENT), driver="mppi"),
        GraphNode("camera_blob_tracker", ("camera_blob_tracker.yaml",), SIM_TIME),
        GraphNode("state_estimator", ("state_estimator.yaml",), SIM_TIME),
        GraphNode("random_driver", ("random_driver_diffdrive.yaml",), SIM_TIME,
                  driver="random"),
        GraphNode("latent_inference", ("latent_inference.yaml",), SIM_TIME, driver="mppi"),
        GraphNode("mppi_planner", ("mppi_diffdrive_goal.yaml", "mppi_planner_diffdrive.yaml"),
                  SIM_TIME, driver="mppi"),
        GraphNode("bag_recorder", ("bag_recorder.yaml",),
                  {**SIM_TIME, "topics": without_latent(DIFFDRIVE_TOPICS)}, recorder=True,
                  driver="random"),
        GraphNode("bag_recorder", ("bag_recorder.yaml",), SIM_TIME, recorder=True,
                  driver="mppi"),
    ),
    "sim_quadrotor": (
        GraphNode("sim_bridge", ("sim_bridge_quadrotor.yaml", WAIT_FOR_LATENT)),
        GraphNode("latent_inference", ("latent_inference_quadrotor.yaml",), SIM_TIME),
        GraphNode("mppi_planner", ("mppi_quadrotor.yaml", "mppi_planner_quadrotor.yaml"),
                  SIM_TIME),
        GraphNode("bag_recorder", ("bag_recorder_quadrotor.yaml",), SIM_TIME, recorder=True),
    ),
    # The real Sphero BOLT: wall clock, live camera, sphero_driver in place of sim_bridge;
    # texture_labeler labels /robot/pose from the hand-labelled layout of your table (its
    # `layout` parameter). Driver random: random_driver collects data; driver mppi: latent +
    # realtime planner over models/sphero/adnode_p2 (or --model).
    "sphero": (
        GraphNode("sphero_driver", ("sphero_driver.yaml",)),
        GraphNode("camera_driver", ("camera_driver.yaml",), {"fps": SPHERO_FPS}),
        GraphNode("camera_blob_tracker", ("camera_blob_tracker.yaml",)),
        GraphNode("state_estimator", ("state_estimator.yaml",),
                  {"mode": "live", "fps": SPHERO_FPS, "control_dt_s": SPHERO_DT_S}),
        GraphNode("texture_labeler", ("texture_labeler.yaml",)),
        GraphNode("random_driver", ("random_driver.yaml",), driver="random"),
        GraphNode("latent_inference", ("latent_inference_sphero.yaml",), driver="mppi"),
        GraphNode("mppi_planner", SPHERO_PLANNER_FILES, {"mode": "realtime"}, driver="mppi"),
        GraphNode("bag_recorder", ("bag_recorder_sphero.yaml",),
                  {"topics": without_latent(SPHERO_TOPICS)}, recorder=True, driver="random"),
        GraphNode("bag_recorder", ("bag_recorder_sphero.yaml",), {"topics": SPHERO_TOPICS},
                  recorder=True, driver="mppi"),
    ),
    # The Sphero stand-in in lock-step: the camera pipeline's /robot/odom drives random_driver
    # (driver random: data collection) or latent_inference + mppi_planner (driver mppi: what
    # `adnode eval sphero` runs); texture_labeler labels /robot/pose (the bridge publishes no
    # env factors for the sphero); a bag trains `adnode train sphero --state-topic /robot/odom`.
    "sim_sphero": (
        GraphNode("sim_bridge", ("sim_bridge_sphero.yaml",),
                  {"layout": SIM_SPHERO_LAYOUT, "episode_steps": SIM_SPHERO_EPISODE_STEPS},
                  driver="random"),
        GraphNode("sim_bridge", ("sim_bridge_sphero.yaml", WAIT_FOR_LATENT),
                  {"layout": SIM_SPHERO_LAYOUT, "episode_steps": SIM_SPHERO_EPISODE_STEPS},
                  driver="mppi"),
        GraphNode("camera_blob_tracker", ("camera_blob_tracker.yaml",), SIM_TIME),
        GraphNode("state_estimator", ("state_estimator.yaml",),
                  {**SIM_TIME, "fps": SPHERO_FPS, "control_dt_s": SPHERO_DT_S}),
        GraphNode("texture_labeler", ("texture_labeler.yaml",),
                  {**SIM_TIME, "layout": SIM_SPHERO_LAYOUT}),
        GraphNode("random_driver", ("random_driver.yaml",),
                  {**SIM_TIME, "layout": SIM_SPHERO_LAYOUT}, driver="random"),
        GraphNode("latent_inference", ("latent_inference_sphero.yaml",), SIM_TIME,
                  driver="mppi"),
        GraphNode("mppi_planner", SPHERO_PLANNER_FILES, SIM_TIME, driver="mppi"),
        GraphNode("bag_recorder", ("bag_recorder_sphero.yaml",),
                  {**SIM_TIME, "topics": without_latent(SIM_SPHERO_TOPICS)}, recorder=True,
                  driver="random"),
        GraphNode("bag_recorder", ("bag_recorder_sphero.yaml",),
                  {**SIM_TIME, "topics": SIM_SPHERO_TOPICS}, recorder=True, driver="mppi"),
    ),
}


def parse_node_params(items: Sequence[str]) -> dict[str, list[str]]:
    """``NODE=FILE`` items (``adnode graph --node-params``) as {node: [files]}; ValueError
    naming a malformed item."""
    out: dict[str, list[str]] = {}
    for item in items:
        node, sep, path = item.partition("=")
        if not sep or not node or not path:
            raise ValueError(f"--node-params {item!r}: expected NODE=FILE, e.g. "
                             "camera_blob_tracker=my_tracker.yaml")
        out.setdefault(node, []).append(path)
    return out


def config_dir() -> Path:
    """config/ of the source tree, else share/adnode_ros/config of an installed package."""
    return package_config_dir()


def graph_env(env: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment additions of a graph's processes: ``env``, plus the Fast DDS profile
    unless the caller or the user's environment names one."""
    out = dict(env or {})
    if FASTDDS_PROFILE_ENV not in out and FASTDDS_PROFILE_ENV not in os.environ:
        out[FASTDDS_PROFILE_ENV] = str(config_dir() / FASTDDS_PROFILE)
    return out


def has_driver_choice(name: str) -> bool:
    """Whether graph ``name`` has nodes that run with one driver only (sim_diffdrive and the
    Sphero graphs)."""
    return any(n.driver for n in GRAPHS.get(name, ()))


def default_driver(name: str) -> str:
    """The driver graph ``name`` runs without ``--driver`` ("" for a graph without a choice)."""
    return DEFAULT_DRIVERS.get(name, "") if has_driver_choice(name) else ""


def node_part(executable: str) -> str:
    """The part (:data:`PARTS`) an executable runs in when the graph is split."""
    return "planner" if executable in PLANNER_PART else "robot"


def graph_nodes(name: str, record: bool = False, driver: str | None = None,
                part: str | None = None) -> tuple[GraphNode, ...]:
    """The nodes of graph ``name``: the recorder only with ``record``, driver-specific nodes
    only for ``driver`` (:data:`DRIVERS`; None = the graph's :data:`DEFAULT_DRIVERS`), only
    those of ``part`` (:data:`PARTS`; None = the whole graph). ValueError for an unknown
    part, a part of a graph (with that driver) that has no planner to split off, and the
    recorder asked of the planner part."""
    if part is not None:
        if part not in PARTS:
            raise ValueError(f"unknown part {part!r}; choose one of {', '.join(PARTS)}")
        whole = graph_nodes(name, record, driver)
        if not any(node_part(n.executable) == "planner" for n in whole):
            chosen = driver or default_driver(name)
            raise ValueError(f"graph {name}{f' with driver {chosen}' if chosen else ''} has "
                             "no parts: nothing of it runs on a planner host (a graph splits "
                             "when it runs latent_inference + mppi_planner: --driver mppi)")
        if record and part == "planner":
            raise ValueError("--record: the recorder runs in the robot part (it records the "
                             "camera topics, which stay on the robot's host)")
        return tuple(n for n in whole if node_part(n.executable) == part)
    if name not in GRAPHS:
        raise ValueError(f"unknown graph {name!r}; choose one of {', '.join(GRAPHS)}")
    if driver is not None and driver not in DRIVERS:
        raise ValueError(f"unknown driver {driver!r}; choose one of {', '.join(DRIVERS)}")
    if driver is not None and not has_driver_choice(name):
        raise ValueError(f"graph {name} has no driver choice (sim_diffdrive and the Sphero "
                         "graphs have)")
    chosen = driver or default_driver(name)
    return tuple(n for n in GRAPHS[name] if (record or not n.recorder)
                 and n.driver in ("", chosen))


def start_graph(name: str, log_dir: Path, overrides: Mapping[str, Mapping[str, Any]] = {},
                record: bool = False, env: Mapping[str, str] | None = None,
                driver: str | None = None,
                params_files: Mapping[str, Sequence[str | Path]] = {},
                part: str | None = None, view: int | None = None,
                compose: bool = True) -> list[NodeProcess]:
    """Start every node of graph ``name`` (of its ``part`` only, :func:`graph_nodes`) as a
    process, logs in ``log_dir/<node>.log``; with ``compose`` (default) two or more of its
    :data:`~adnode_ros.launching.COMPOSABLE` nodes run in one ``node_container`` (its log
    theirs) where the first would start (the latency bound needs it, benchmarks/README.md).

    ``overrides`` maps an executable to ``-p`` parameters that win over its params files
    (e.g. ``{"sim_bridge": {"initial_state": [...]}}``); ``params_files`` maps an executable to
    further params files read after the graph's own (yours: a calibrated tracker, your robot's
    driver settings); a key naming no node of the graph is an error, and so is a missing file;
    ``driver`` as in :func:`graph_nodes`. With ``record`` the sim_bridge waits for the recorder
    (``wait_for_recorder``, unless an override says otherwise). With ``view`` (a port) the live
    view runs too (:func:`view_node`, in the robot part) and the planner publishes its rollout
    markers (``publish_rollouts``). Returns the processes in start order.
    """
    nodes = graph_nodes(name, record, driver, part)
    if view is not None and part != "planner":
        nodes = (*nodes, view_node(name, view, _latent_model(nodes, overrides)))
    unknown = (set(overrides) | set(params_files)) - {n.executable for n in nodes}
    if unknown:
        where = f"graph {name}" + (f" part {part}" if part else "")
        raise ValueError(f"{where} has no node(s) {', '.join(sorted(unknown))}")
    missing = [str(f) for files in params_files.values() for f in files if not Path(f).is_file()]
    if missing:
        raise ValueError(f"params file(s) not found: {', '.join(missing)}")
    cfg = config_dir()
    log_dir.mkdir(parents=True, exist_ok=True)
    env = graph_env(env)
    launched: list[tuple[str, dict, list[Path]]] = []
    for node in nodes:
        files = [cfg / f for f in node.params_files]
        files += [Path(f) for f in params_files.get(node.executable, ())]
        graph_params = {"wait_for_recorder": True} \
            if record and node.executable == "sim_bridge" else {}
        if view is not None and node.executable == "mppi_planner":
            graph_params = {"publish_rollouts": True}
        launched.append((node.executable, {**node.params, **graph_params,
                                           **overrides.get(node.executable, {})}, files))
    started: list[NodeProcess] = []
    try:
        for proc in node_processes(launched, log_dir, env, compose):
            started.append(proc)   # each as it starts: stopped if a later one fails
    except BaseException:
        stop_graph(started)
        raise
    return started


def _interrupt(processes: Sequence[NodeProcess]) -> None:
    for proc in processes:
        if proc.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.proc.pid, signal.SIGINT)


def _wait(processes: Sequence[NodeProcess], timeout: float,
          sigterm_after: float | None = None) -> None:
    """Wait for ``processes``, SIGKILL what runs ``timeout`` s on; with ``sigterm_after``,
    first SIGTERM what runs that long (launch's escalation: a node still starting when its
    SIGINT came, before it set up its handlers, stops cleanly on the SIGTERM)."""
    deadline = time.monotonic() + timeout
    if sigterm_after is not None:
        early = time.monotonic() + sigterm_after
        for proc in processes:
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.proc.wait(max(0.0, early - time.monotonic()))
        for proc in processes:
            if proc.proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.proc.pid, signal.SIGTERM)
    for proc in processes:
        try:
            proc.proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.proc.pid, signal.SIGKILL)
            proc.proc.wait()


@contextlib.contextmanager
def _signals_deferred() -> Iterator[list[int]]:
    """While stopping: SIGINT / SIGTERM to this process are noted, not raised, so a second
    Ctrl-C cannot cut the recorder's close short or orphan a node."""
    got: list[int] = []
    try:
        old = {sig: signal.signal(sig, lambda signum, frame: got.append(signum))
               for sig in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:   # not the main thread: nothing to defer
        yield got
        return
    try:
        yield got
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def stop_graph(processes: list[NodeProcess], timeout: float = STOP_TIMEOUT_S,
               recorder_timeout: float = RECORDER_STOP_TIMEOUT_S) -> dict[str, int]:
    """SIGINT (Ctrl-C) to every node's process group once and wait for them, the recorder last:
    it gets its SIGINT once the others have exited, so it has everything they published. A
    node still running ``timeout`` s after its SIGINT (the recorder: ``recorder_timeout``) is
    SIGKILLed; the others get a SIGTERM half-way (a node still starting up when its SIGINT came
    may not have caught it). Returns each node's exit code.

    The recorder gets one SIGINT only: a second signal cuts its draining short."""
    first = [p for p in processes if p.node != RECORDER]
    last = [p for p in processes if p.node == RECORDER]
    with _signals_deferred():
        _interrupt(first)
        _wait(first, timeout, sigterm_after=timeout / 2)
        _interrupt(last)
        _wait(last, recorder_timeout)
    return {proc.node: proc.proc.returncode for proc in processes}


def describe_exit(name: str, proc: NodeProcess) -> str:
    """The report of a node that exited: name, exit code (or signal), log path, last lines."""
    code = proc.proc.returncode
    how = f"was killed by {signal.Signals(-code).name}" if code < 0 else f"exited with code {code}"
    tail = "".join(f"\n    {line}" for line in proc.log_tail(LOG_TAIL_LINES))
    return (f"graph {name}: {proc.node} (pid {proc.proc.pid}) {how}; log "
            f"{proc.log_path}{':' if tail else ''}{tail}")


def wait_for_monitor(monitor: NodeProcess, graph: list[NodeProcess], deadline: float,
                     what: str = "the goal run") -> int:
    """The monitor's exit code once it has decided ``what``; RuntimeError when a graph node
    exits first (its log's last line named) or at ``deadline`` (monotonic s)."""
    while time.monotonic() < deadline:
        try:
            return monitor.wait(WATCH_PERIOD_S)
        except subprocess.TimeoutExpired:
            pass
        dead = next((p for p in graph if p.proc.poll() is not None), None)
        if dead is not None:
            tail = dead.log_path.read_text(errors="replace").strip().splitlines()[-1:] \
                if dead.log_path and dead.log_path.exists() else []
            raise RuntimeError(f"{dead.node} exited with {dead.proc.returncode} during the run: "
                               f"{' '.join(tail)} (log {dead.log_path})")
    raise RuntimeError(f"{what} was not decided in time; logs in "
                       f"{monitor.log_path.parent if monitor.log_path else '?'}")


def _raise_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def run_graph(name: str, log_dir: Path, overrides: Mapping[str, Mapping[str, Any]] = {},
              record: bool = False, driver: str | None = None,
              params_files: Mapping[str, Sequence[str | Path]] = {},
              respawn: bool = False, respawn_delay_s: float = RESPAWN_DELAY_S,
              exit_on_node_exit: bool = False, env: Mapping[str, str] | None = None,
              part: str | None = None, view: int | None = None,
              compose: bool = True) -> int:
    """Start graph ``name`` (or its ``part``, :func:`graph_nodes`) and run it with launch
    semantics until Ctrl-C or SIGTERM: a node that exits is reported and the others keep
    running; with ``respawn`` it is restarted ``respawn_delay_s`` later; with
    ``exit_on_node_exit`` the graph stops instead; ``view`` and ``compose`` as in
    :func:`start_graph` (a respawn restarts the container: every node in it). Stops
    the recorder last. Returns 0 when no node exited on its own and every node stopped
    cleanly."""
    if respawn and exit_on_node_exit:
        raise ValueError("--respawn and --exit-on-node-exit exclude each other")
    if not respawn_delay_s >= 0:
        raise ValueError(f"--respawn-delay must be >= 0 s, got {respawn_delay_s}")
    # Our own handlers for both signals, whatever this process inherited: a shell starts a
    # background job with SIGINT ignored, and Python then installs no KeyboardInterrupt.
    old = {sig: signal.signal(sig, _raise_interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        return _watch_graph(name, log_dir, overrides, record, driver, params_files, respawn,
                            respawn_delay_s, exit_on_node_exit, env, part, view, compose)
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def _watch_graph(name: str, log_dir: Path, overrides: Mapping[str, Mapping[str, Any]],
                 record: bool, driver: str | None,
                 params_files: Mapping[str, Sequence[str | Path]], respawn: bool,
                 respawn_delay_s: float, exit_on_node_exit: bool,
                 env: Mapping[str, str] | None, part: str | None,
                 view: int | None = None, compose: bool = True) -> int:
    """:func:`run_graph` once its signal handlers are installed."""
    try:
        processes = start_graph(name, log_dir, overrides, record, env=env, driver=driver,
                                params_files=params_files, part=part, view=view,
                                compose=compose)
    except KeyboardInterrupt:   # start_graph has stopped what it had started
        print(f"graph {name}: interrupted while starting; stopped", flush=True)
        return 130
    if part:
        name = f"{name} ({part} part)"
    print(f"graph {name}: started " + ", ".join(f"{p.node} (pid {p.proc.pid})"
                                               for p in processes)
          + f"; logs in {log_dir}; Ctrl-C stops it", flush=True)
    exited: list[str] = []
    reported: set[int] = set()   # indices in processes of exits already reported
    due: dict[int, float] = {}   # index in processes -> when to respawn it (monotonic s)
    try:
        while True:
            time.sleep(WATCH_PERIOD_S)
            for i, proc in enumerate(processes):
                if proc.proc.poll() is None or i in reported:
                    continue
                reported.add(i)
                exited.append(proc.node)
                print(describe_exit(name, proc), flush=True)
                if respawn:
                    due[i] = time.monotonic() + respawn_delay_s
                    print(f"graph {name}: respawning {proc.node} in {respawn_delay_s:g} s",
                          flush=True)
            for i, at in list(due.items()):
                if time.monotonic() >= at:
                    del due[i]
                    reported.discard(i)
                    processes[i] = processes[i].restart()
                    print(f"graph {name}: respawned {processes[i].node} (pid "
                          f"{processes[i].proc.pid}, restart {processes[i].restarts})",
                          flush=True)
            running = [p for p in processes if p.proc.poll() is None]
            if exited and (exit_on_node_exit or not (running or due)):
                why = "a node exited (--exit-on-node-exit)" if exit_on_node_exit else \
                    "every node has exited"
                print(f"graph {name}: stopping: {why}", flush=True)
                break
    except KeyboardInterrupt:
        print(f"graph {name}: stopping (the recorder last)", flush=True)
    codes = stop_graph(processes)
    for proc in processes:   # the one-line errors of every node that stopped with one
        errors = [line for line in proc.log_tail(LOG_TAIL_LINES) if line.startswith("error:")]
        if errors:
            print(f"graph {name}: {proc.node}: {errors[-1]}")
    order = [p.node for p in processes if p.node != RECORDER] + \
        [p.node for p in processes if p.node == RECORDER]
    print(f"graph {name}: stopped " + ", ".join(f"{n} {codes[n]}" for n in order)
          + " (exit codes, in stop order)", flush=True)
    return 0 if not exited and all(c == 0 for c in codes.values()) else 1


def launch_description(name: str):
    """The ``launch.LaunchDescription`` of graph ``name`` for ``ros2 launch`` (full ROS 2
    installs only: imports launch and launch_ros). Argument ``record:=true`` adds the
    recorder (and makes the sim_bridge wait for it), ``driver:=random|mppi`` picks the driver
    where the graph has a choice, ``part:=robot|planner`` starts one part of the split graph
    (default ``all``; with a driver that runs no planner, ``planner`` starts nothing); the
    Fast DDS profile is set as :func:`graph_env` sets it.
    Respawn is launch's own (``respawn=True`` on a Node), so nodes are not respawned here."""
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
    from launch.conditions import IfCondition
    from launch.substitutions import EnvironmentVariable, LaunchConfiguration, PythonExpression
    from launch_ros.actions import Node

    cfg = config_dir()
    record = LaunchConfiguration("record")
    actions = [
        DeclareLaunchArgument("record", default_value="false",
                              description="also run bag_recorder (bags/<date>)"),
        SetEnvironmentVariable(FASTDDS_PROFILE_ENV, EnvironmentVariable(
            FASTDDS_PROFILE_ENV, default_value=str(cfg / FASTDDS_PROFILE))),
    ]
    if has_driver_choice(name):
        actions.append(DeclareLaunchArgument("driver", default_value=default_driver(name),
                                             choices=list(DRIVERS),
                                             description="who drives /cmd_vel: random_driver "
                                             "(data collection) or mppi (latent + planner)"))
    actions.append(DeclareLaunchArgument("part", default_value="all",
                                         choices=["all", *PARTS],
                                         description="the whole graph, or one part of it on "
                                         "its host: robot (drivers, camera pipeline, recorder) "
                                         "or planner (latent_inference + mppi_planner)"))
    for node in GRAPHS[name]:
        tests = ["'", LaunchConfiguration("part"), f"' in ('all', '{node_part(node.executable)}')"]
        if node.recorder:
            tests += [" and '", record, "'.lower() in ('true', '1')"]
        if node.driver:
            tests += [" and '", LaunchConfiguration("driver"), f"' == '{node.driver}'"]
        condition = IfCondition(PythonExpression(tests))
        params = dict(node.params)
        if node.executable == "sim_bridge":
            params["wait_for_recorder"] = record
        actions.append(Node(
            package=PACKAGE, executable=node.executable, name=node.executable, output="screen",
            parameters=[str(cfg / f) for f in node.params_files] + [params],
            condition=condition))
    return LaunchDescription(actions)
