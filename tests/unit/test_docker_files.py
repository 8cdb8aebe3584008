"""docker/ cannot be built here (no Docker daemon); these checks keep it in step with the
project: the image runs the README/CI set-up script and the colcon build, and the compose
files start graphs that exist, with host networking and (Sphero) the host's D-Bus."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import yaml
from adnode_ros.graph import GRAPHS

DOCKER = Path(__file__).resolve().parents[2] / "docker"


def service(name: str) -> dict:
    doc = yaml.safe_load((DOCKER / name).read_text())
    (svc,) = doc["services"].values()
    return svc


def graph_of(svc: dict) -> str:
    words = shlex.split(svc["command"][-1]) if svc["command"][0] == "bash" else svc["command"]
    return words[words.index("graph") + 1]


def test_the_image_runs_the_ci_setup_script_and_builds_the_workspace():
    text = (DOCKER / "Dockerfile").read_text()
    assert re.search(r"^FROM ros:jazzy$", text, re.MULTILINE)
    runs = [line for line in text.splitlines() if line.startswith("RUN ")]
    assert any("bash scripts/setup.sh" in r for r in runs)
    assert any("cd ros2_ws" in r and "colcon build" in r for r in runs)
    assert (DOCKER.parent / "scripts/setup.sh").is_file()


def test_the_compose_files_start_existing_graphs_with_what_they_need():
    sim, sphero = service("compose.sim.yaml"), service("compose.sphero.yaml")
    assert graph_of(sim) == "sim_diffdrive" and graph_of(sphero) == "sphero"
    assert {graph_of(sim), graph_of(sphero)} <= set(GRAPHS)
    for svc in (sim, sphero):
        assert svc["network_mode"] == "host" and svc["stop_signal"] == "SIGINT"
        assert svc["build"]["dockerfile"] == "docker/Dockerfile"
    assert any(v.startswith("/run/dbus/") for v in sphero["volumes"])
    assert "untested here" in (DOCKER / "README.md").read_text().lower()
