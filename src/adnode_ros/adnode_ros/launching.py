"""Start and stop node processes without ros2 launch (not on PyPI): each node runs as
``python -m adnode_ros.nodes.<name> --ros-args -p k:=v …`` in its own process group."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

import yaml


def ros_value(value) -> str:
    """A parameter value in ``-p name:=value`` syntax (YAML flow)."""
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(ros_value(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()
    return repr(value)


def ros_args(params: dict | None, params_file: Path | Sequence[Path] | None) -> list[str]:
    """``--ros-args`` with the params files (later ones win, as with ros2 run), then each
    parameter as ``-p name:=value``."""
    args = ["--ros-args"]
    files = [params_file] if isinstance(params_file, (str, Path)) else params_file or []
    for path in files:
        args += ["--params-file", str(path)]
    for key, value in (params or {}).items():
        args += ["-p", f"{key}:={ros_value(value)}"]
    return args


#: The executable of a node container (nodes/node_container.py).
CONTAINER = "node_container"
#: The nodes a container can hold: executable → (module, node class). Nodes with their own
#: spin (bag_recorder's drain, live_view's rate, the bridges' and drivers' orderly stop) run
#: as processes of their own.
COMPOSABLE = {
    "camera_blob_tracker": ("adnode_ros.nodes.camera_blob_tracker", "CameraBlobTracker"),
    "state_estimator": ("adnode_ros.nodes.state_estimator", "StateEstimatorNode"),
    "texture_labeler": ("adnode_ros.nodes.texture_labeler", "TextureLabelerNode"),
    "latent_inference": ("adnode_ros.nodes.latent_inference", "LatentInference"),
    "mppi_planner": ("adnode_ros.nodes.mppi_planner", "MPPIPlanner"),
}
#: A node of a container: (executable, parameters, params files).
Composed = tuple[str, dict, Sequence[Path]]


class NodeProcess:
    """One node executable as a child process; ``stop()`` sends SIGINT and waits. With
    ``composed`` the process is a node container (nodes/node_container.py) holding those
    nodes, each with its own parameters and params files; ``node`` then names it (its log)."""

    def __init__(self, node: str, params: dict | None = None, log_dir: Path | None = None,
                 env: dict[str, str] | None = None,
                 params_file: Path | Sequence[Path] | None = None, append_log: bool = False,
                 composed: Sequence[Composed] | None = None) -> None:
        self._args = (node, params, log_dir, env, params_file)
        self._composed = composed
        #: How many times this node was started before this process (respawn).
        self.restarts = 0
        if composed:
            cmd = [sys.executable, "-m", f"adnode_ros.nodes.{CONTAINER}"]
            for executable, own, files in composed:
                cmd += [executable, *ros_args(own, files), "--"]
        else:
            cmd = [sys.executable, "-m", f"adnode_ros.nodes.{node}",
                   *ros_args(params, params_file)]
        self.node = node
        #: The executables this process runs (a container's nodes, else ``node``).
        self.nodes = tuple(name for name, _, _ in composed) if composed else (node,)
        self.log_path = (log_dir / f"{node}.log") if log_dir else None
        out = open(self.log_path, "a" if append_log else "w") \
            if self.log_path else subprocess.DEVNULL  # noqa: SIM115
        self.proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT,
                                     env={**os.environ, **(env or {})}, start_new_session=True)
        if self.log_path:
            out.close()   # the child holds its own descriptor

    def restart(self) -> NodeProcess:
        """The same node started again (respawn), appending to the same log."""
        if self.log_path:
            with open(self.log_path, "a") as log:
                log.write(f"--- respawned ({self.restarts + 1}) after exit code "
                          f"{self.proc.returncode} ---\n")
        new = NodeProcess(*self._args, append_log=True, composed=self._composed)
        new.restarts = self.restarts + 1
        return new

    def log_tail(self, lines: int) -> list[str]:
        """The last ``lines`` non-empty lines of the node's log (none without a log)."""
        if not self.log_path or not self.log_path.is_file():
            return []
        text = self.log_path.read_text(errors="replace").splitlines()
        return [line for line in text if line.strip()][-lines:]

    def wait(self, timeout: float | None = None) -> int:
        """Wait for the process to exit; its return code."""
        return self.proc.wait(timeout)

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT (Ctrl-C) to the process group, then SIGKILL after ``timeout`` s."""
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        return self.proc.returncode


def log_of(processes: Sequence[NodeProcess], executable: str) -> Path | None:
    """The log of the process that runs ``executable`` (its own, or its container's); None
    when none of ``processes`` runs it or it has no log."""
    return next((p.log_path for p in processes if executable in p.nodes), None)


def node_processes(nodes: Sequence[Composed], log_dir: Path | None,
                   env: dict[str, str] | None, compose: bool,
                   container: str = CONTAINER) -> Iterator[NodeProcess]:
    """Start ``nodes`` ((executable, parameters, params files), in start order) as processes,
    yielding each once started: one per node, or with ``compose`` the :data:`COMPOSABLE` ones
    (two or more) in one node container named ``container`` where the first would start."""
    held = [n for n in nodes if n[0] in COMPOSABLE] if compose else []
    held = held if len(held) > 1 else []
    for executable, params, files in nodes:
        if all(executable != h[0] for h in held):
            yield NodeProcess(executable, params, log_dir=log_dir, env=env, params_file=files)
        elif executable == held[0][0]:
            yield NodeProcess(container, log_dir=log_dir, env=env, composed=held)
