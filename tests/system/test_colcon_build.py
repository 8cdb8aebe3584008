"""colcon build of ros2_ws yields what `ros2 run adnode_ros <node>` looks up on Jazzy."""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def node_executables() -> list[str]:
    """The NODES table of setup.py: one console script per node."""
    tree = ast.parse((REPO / "src/adnode_ros/setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "NODES":
            return list(ast.literal_eval(node.value))
    raise AssertionError("setup.py has no NODES table")


@pytest.fixture(scope="module")
def install_dir(tmp_path_factory) -> Path:
    colcon = Path(sys.executable).parent / "colcon"
    if not colcon.exists():
        colcon = Path(shutil.which("colcon") or "colcon")
    work = tmp_path_factory.mktemp("colcon")
    out = subprocess.run(
        [str(colcon), "--log-base", str(work / "log"), "build",
         "--base-paths", str(REPO / "ros2_ws" / "src"),
         "--build-base", str(work / "build"), "--install-base", str(work / "install")],
        cwd=work, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    return work / "install"


def test_every_node_executable_and_the_ament_marker_are_installed(install_dir):
    nodes = node_executables()
    assert "sim_bridge" in nodes
    lib = install_dir / "adnode_ros" / "lib" / "adnode_ros"
    for exe in nodes:
        assert (lib / exe).is_file() and os.access(lib / exe, os.X_OK), exe
    share = install_dir / "adnode_ros" / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / "adnode_ros").is_file()
    assert (share / "adnode_ros" / "package.xml").is_file()
    assert (share / "adnode_ros" / "config" / "sim_bridge.yaml").is_file()


def test_installed_executable_runs_and_rejects_unknown_parameters(install_dir):
    """The installed sim_bridge starts and exits non-zero with one clear line for a bad
    parameter (so a broken entry point cannot pass this test)."""
    exe = install_dir / "adnode_ros" / "lib" / "adnode_ros" / "sim_bridge"
    out = subprocess.run([str(exe), "--ros-args", "-p", "no_such_parameter:=1"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "unknown parameter(s) no_such_parameter" in out.stderr
