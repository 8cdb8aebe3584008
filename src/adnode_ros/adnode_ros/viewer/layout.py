"""The Foxglove layout of the live view, written with foxglove-sdk's layout API (so the shipped
docs/viewer/foxglove_<robot>.json files are made from code: ``adnode view layout --robot R``
prints one, and a test checks the shipped files are what it prints).

Left, the 3-D scene in ``odom``: the robot's odometry and trail, the goal or path, the planned
path and the rollout markers (3-D for the quadrotor); right, the annotated camera, the planner's
step sources, its compute time and effective sample size, and the latent with the factors it
decodes to beside the true ones. The scene and the plots read only the graph's own topics where
a recorded bag has them too (/robot/odom, /robot/planned_path, /plan, /robot/latent,
/sim/env_factors), so the same layout opens a bag; the /view/* panels stay empty there.
"""

from __future__ import annotations

import json

import foxglove.layouts as fl

from adnode_ros.robots import get_robot
from adnode_ros.viewer.live import CAMERA, LATENT, PLANNER, TRAIL

#: Latent components and factors the plots show (the diff-drive's texture has 6 factors; the
#: quadrotor's wind 1 or 3): the first few of each.
PLOTTED = 4


def _scene() -> fl.ThreeDeePanel:
    topics = {
        "/robot/odom": fl.BaseRendererPoseTopicSettings(visible=True),
        TRAIL: fl.BaseRendererPosesTopicSettings(visible=True),
        "/robot/planned_path": fl.BaseRendererPosesTopicSettings(visible=True),
        "/plan": fl.BaseRendererPosesTopicSettings(visible=True),
        "/goal_pose": fl.BaseRendererPoseTopicSettings(visible=True),
        "/mppi/rollouts": fl.BaseRendererRosMarkerTopicSettings(visible=True),
    }
    return fl.ThreeDeePanel(title="odom: pose, trail, goal / path, plan, MPPI rollouts",
                            config=fl.ThreeDeeConfig(fixed_frame="odom", follow_tf="odom",
                                                     topics=topics))


def _plot(title: str, paths: list[str]) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=p, enabled=True, timestamp_method="receiveTime")
               for p in paths], show_legend=True))


def layout(robot: str = "diffdrive") -> fl.Layout:
    """The live view's layout for ``robot`` (its factor labels in the last plot)."""
    labels = get_robot(robot).env_factor_labels[:PLOTTED]
    camera = fl.ImagePanel(title="camera: patches and estimated pose",
                           config=fl.ImageConfig(image_mode=fl.ImageModeConfig(
                               image_topic=CAMERA)))
    sources = fl.StateTransitionsPanel(
        title="planner step source", config=fl.StateTransitionsConfig(paths=[
            fl.StateTransitionsSeries(value=f"{PLANNER}.source", label="source",
                                      timestamp_method="receiveTime")]))
    timing = _plot("planner compute (ms) and effective samples",
                   [f"{PLANNER}.compute_ms", f"{PLANNER}.effective_samples"])
    latent = _plot("latent z̃", [f"/robot/latent.position[{i}]" for i in range(PLOTTED)])
    factors = _plot("factors: decoded from z̃ and true",
                    [f"{LATENT}.{kind}.{label}" for label in labels
                     for kind in ("decoded", "true")])
    right = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=2, content=camera),
        fl.SplitItem(content=sources), fl.SplitItem(content=timing),
        fl.SplitItem(content=latent), fl.SplitItem(content=factors)])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=3, content=_scene()), fl.SplitItem(proportion=2, content=right)]))


def layout_json(robot: str = "diffdrive") -> str:
    """The layout as the JSON Foxglove imports (Layouts → Import from file), indented."""
    return json.dumps(json.loads(layout(robot).to_json()), indent=1, ensure_ascii=False) + "\n"

