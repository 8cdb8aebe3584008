"""Start and stop node processes without ros2 launch (not on PyPI): each node runs as
``python -m adnode_ros.nodes.<name> --ros-args -p k:=v …`` in its own process group."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Sequence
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


class NodeProcess:
    """One node executable as a child process; ``stop()`` sends SIGINT and waits."""

    def __init__(self, node: str, params: dict | None = None, log_dir: Path | None = None,
                 env: dict[str, str] | None = None,
                 params_file: Path | Sequence[Path] | None = None) -> None:
        cmd = [sys.executable, "-m", f"adnode_ros.nodes.{node}", "--ros-args"]
        files = [params_file] if isinstance(params_file, (str, Path)) else params_file or []
        for path in files:  # later files win, as with ros2 run
            cmd += ["--params-file", str(path)]
        for key, value in (params or {}).items():
            cmd += ["-p", f"{key}:={ros_value(value)}"]
        self.node = node
        self.log_path = (log_dir / f"{node}.log") if log_dir else None
        out = open(self.log_path, "w") if self.log_path else subprocess.DEVNULL  # noqa: SIM115
        self.proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT,
                                     env={**os.environ, **(env or {})}, start_new_session=True)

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
