"""ament_python package adnode_ros: builds with colcon and installs with pip."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "adnode_ros"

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
}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    package_data={PACKAGE: ["sim/assets/*.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.xml")),
        (f"share/{PACKAGE}/config/scenarios", glob("config/scenarios/*.yaml")),
        (f"share/{PACKAGE}/config/sphero_layouts", glob("config/sphero_layouts/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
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
