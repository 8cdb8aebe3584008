"""colcon build of ros2_ws yields what `ros2 run adnode_ros <node>` looks up on Jazzy."""

from __future__ import annotations

import ast
import os
import shutil
import signal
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


def installed_env(install_dir: Path) -> dict[str, str]:
    """What `source install/setup.bash` sets for this package: the installed Python package
    first on the path (not the checkout's editable one) and the ament index prefixes."""
    prefix = install_dir / "adnode_ros"
    site = next(prefix.glob("lib/python3*/site-packages"))
    env = dict(os.environ, PYTHONPATH=str(site), PYTHONUNBUFFERED="1")
    env["AMENT_PREFIX_PATH"] = os.pathsep.join([str(prefix), sys.prefix])
    return env


def test_the_shipped_models_and_sample_bags_are_installed(install_dir):
    share = install_dir / "adnode_ros" / "share" / "adnode_ros"
    for robot in ("diffdrive", "quadrotor", "sphero", "msd"):
        for kind in ("adnode_p1", "adnode_p2"):
            for name in ("model.pt", "config.json"):
                installed, shipped = share / "models" / robot / kind / name, \
                    REPO / "models" / robot / kind / name
                assert installed.is_file() and installed.stat().st_size > 0, installed
                assert shipped.is_file()
    assert (share / "bags" / "diffdrive_sample" / "metadata.yaml").is_file()


def test_the_planner_runs_with_the_installed_params_files_outside_the_checkout(install_dir,
                                                                               tmp_path):
    """`ros2 run adnode_ros mppi_planner --ros-args --params-file <share>/config/...` from a
    directory outside the checkout: model_path models/diffdrive/adnode_p2 resolves against
    share/adnode_ros (issue 15: it failed with 'not a checkpoint directory'); Ctrl-C exits 0."""
    share = install_dir / "adnode_ros" / "share" / "adnode_ros"
    exe = install_dir / "adnode_ros" / "lib" / "adnode_ros" / "mppi_planner"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    assert REPO not in elsewhere.parents and not (elsewhere / "models").exists()
    cmd = [str(exe), "--ros-args", "--params-file", str(share / "config/mppi_diffdrive_goal.yaml"),
           "--params-file", str(share / "config/mppi_planner_diffdrive.yaml")]
    proc = subprocess.Popen(cmd, cwd=elsewhere, env=installed_env(install_dir),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    try:
        for line in proc.stdout:   # until the node says what it loaded (or exits)
            lines.append(line)
            if "lockstep planner for diffdrive" in line:
                break
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            rest, _ = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            rest, _ = proc.communicate()
    log = "".join(lines) + rest
    assert proc.returncode == 0, log
    assert f"from {share / 'models' / 'diffdrive' / 'adnode_p2'};" in log, log
    assert "site-packages" in subprocess.run(   # the installed package ran, not the checkout
        [sys.executable, "-c", "import adnode_ros; print(adnode_ros.__file__)"], cwd=elsewhere,
        env=installed_env(install_dir), capture_output=True, text=True).stdout


def test_an_installed_node_names_where_it_looked_for_a_missing_model(install_dir, tmp_path):
    exe = install_dir / "adnode_ros" / "lib" / "adnode_ros" / "latent_inference"
    share = install_dir / "adnode_ros" / "share" / "adnode_ros"
    out = subprocess.run([str(exe), "--ros-args", "--params-file",
                          str(share / "config/latent_inference.yaml"),
                          "-p", "model_path:=models/diffdrive/no_such_kind"],
                         cwd=tmp_path, env=installed_env(install_dir), capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 2, out
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in out.stderr, out.stderr
    assert "model_path 'models/diffdrive/no_such_kind' not found" in lines[0]
    assert str(share / "models" / "diffdrive" / "no_such_kind") in lines[0]
