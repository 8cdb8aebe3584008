"""The viewers' shipped files: each Foxglove layout is what the code writes (so it cannot drift
from the topics the live view serves), and the RViz config shows the planner's markers and
paths in the frame the graph's messages are in."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from adnode_ros.robots import ROBOT_NAMES
from adnode_ros.viewer.layout import layout_json
from adnode_ros.viewer.live import CAMERA, FORWARDED, LATENT, PLANNER, TRAIL

DOCS = Path(__file__).resolve().parents[2] / "docs" / "viewer"
SERVED = set(FORWARDED) | {TRAIL, CAMERA, PLANNER, LATENT}


def topics_in(node) -> set[str]:
    """Every topic a layout's panels name (keys of ``topics``, ``imageTopic`` and the topic
    part of each message path)."""
    out: set[str] = set()
    if isinstance(node, dict):
        for key, value in node.items():
            if key == "topics" and isinstance(value, dict):
                out |= set(value)
            elif key in ("imageTopic", "value") and isinstance(value, str) and \
                    value.startswith("/"):
                out.add(value.split(".")[0])
            out |= topics_in(value)
    elif isinstance(node, list):
        for item in node:
            out |= topics_in(item)
    return out


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_each_shipped_layout_is_the_one_the_code_writes(robot):
    path = DOCS / f"foxglove_{robot}.json"
    assert path.is_file(), f"{path} missing: adnode view layout --robot {robot} --out {path}"
    assert path.read_text(encoding="utf-8") == layout_json(robot), \
        f"{path} is stale: adnode view layout --robot {robot} --out {path}"
    named = topics_in(json.loads(path.read_text()))
    assert {"/mppi/rollouts", TRAIL, CAMERA, PLANNER, LATENT} <= named
    assert named <= SERVED, named - SERVED


def test_the_rviz_config_shows_the_markers_and_paths_in_odom():
    doc = yaml.safe_load((DOCS / "adnode.rviz").read_text())
    manager = doc["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == "odom"
    displays = {d["Topic"]["Value"]: d["Class"] for d in manager["Displays"] if "Topic" in d}
    assert displays["/mppi/rollouts"] == "rviz_default_plugins/MarkerArray"
    assert displays["/robot/planned_path"] == "rviz_default_plugins/Path"
    assert displays["/robot/odom"] == "rviz_default_plugins/Odometry"
    assert all(c.startswith("rviz_default_plugins/") for c in displays.values())
    assert set(displays) - {"/camera/image_raw"} <= SERVED
