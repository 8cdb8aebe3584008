"""ament_python package adnode_ros: builds with colcon and installs with pip."""

import os
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "adnode_ros"
#: This package's folder and the checkout's root (this file is src/adnode_ros/setup.py; colcon
#: reaches it through the ros2_ws/src link, hence resolve()).
HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
#: What a checkpoint folder holds (dynamics/checkpoint.py); the loss plots stay behind.
CHECKPOINT_FILES = ("model.pt", "config.json")


def shipped_data() -> list[tuple[str, list[str]]]:
    """The shipped checkpoints (models/<robot>/<kind>/) and sample bags (bags/*_sample/) as
    data_files under share/adnode_ros/, so the installed params files' relative
    ``models/<robot>/<kind>`` and ``bags/<name>`` resolve there (node_support/parameters.py) from any
    directory. Nothing when the checkout has no models/ or bags/ (a bare package copy).
    Sources are relative to this folder, as colcon requires (setup.py runs in it)."""
    def rel(path: Path) -> str:
        return os.path.relpath(path, HERE)

    out = []
    for config in sorted(REPO.glob("models/*/*/config.json")):
        folder = config.parent
        files = [rel(folder / f) for f in CHECKPOINT_FILES if (folder / f).is_file()]
        if len(files) == len(CHECKPOINT_FILES):
            out.append((f"share/{PACKAGE}/{folder.relative_to(REPO)}", files))
    for metadata in sorted(REPO.glob("bags/*_sample/metadata.yaml")):
        folder = metadata.parent
        out.append((f"share/{PACKAGE}/{folder.relative_to(REPO)}",
                    sorted(rel(f) for f in folder.iterdir() if f.is_file())))
    return out


#: One executable per node: `ros2 run adnode_ros <name>` finds it under lib/adnode_ros.
NODES = {
    "sim_bridge": "adnode_ros.nodes.sim_bridge:main",
    "camera_blob_tracker": "adnode_ros.nodes.camera_blob_tracker:main",
    "state_estimator": "adnode_ros.nodes.state_estimator:main",
    "bag_recorder": "adnode_ros.nodes.bag_recorder:main",
    "bag_player": "adnode_ros.nodes.bag_player:main",
    "camera_driver": "adnode_ros.nodes.camera_driver:main",
    "latent_inference": "adnode_ros.nodes.latent_inference:main",
    "mppi_planner": "adnode_ros.nodes.mppi_planner:main",
    "goal_monitor": "adnode_ros.nodes.goal_monitor:main",
    "sphero_driver": "adnode_ros.nodes.sphero_driver:main",
    "random_driver": "adnode_ros.nodes.random_driver:main",
    "texture_labeler": "adnode_ros.nodes.texture_labeler:main",
    "graph_bench_probe": "adnode_ros.nodes.graph_bench_probe:main",
    "live_view": "adnode_ros.nodes.live_view:main",
    "node_container": "adnode_ros.nodes.node_container:main",
}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    package_data={PACKAGE: ["sim/assets/*.xml", "eval/paper_reported.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.xml")),
        (f"share/{PACKAGE}/config/scenarios", glob("config/scenarios/*.yaml")),
        (f"share/{PACKAGE}/config/sphero_layouts", glob("config/sphero_layouts/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
        *shipped_data(),
    ],
    install_requires=["setuptools"],
    # `adnode bench planner` compares against pytorch_mppi (a benchmark extra, not needed
    # for anything else): pip install -e "src/adnode_ros[bench]"
    extras_require={"bench": ["pytorch-mppi==0.9.1"]},
    zip_safe=False,
    maintainer="adnode_ros developers",
    maintainer_email="dev@adnode-ros.invalid",
    description="AD-NODE adaptive neural-ODE dynamics + MPPI as a ROS 2 node graph",
    license="MIT",
    entry_points={
        "console_scripts": [f"{name} = {target}" for name, target in NODES.items()]
        + ["adnode = adnode_ros.cli:main"],
    },
)
