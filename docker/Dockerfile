# adnode_ros on ROS 2 Jazzy. The image runs the same set-up script as the README and CI
# (scripts/setup.sh: Mesa EGL from apt, .venv with torch==2.13.0 CPU, the ROS 2 Jazzy PyPI
# wheels, requirements.txt, the package), then colcon-builds ros2_ws/ as
# tests/system/test_colcon_build.py does. Untested here: see docker/README.md.
#
#   docker build -f docker/Dockerfile -t adnode_ros:jazzy .      (from the repository root)
FROM ros:jazzy

ARG DEBIAN_FRONTEND=noninteractive
# optional package indexes for setup.sh's pip (e.g. a CPU-only torch wheel index)
ARG PIP_INDEX_URL
ARG PIP_EXTRA_INDEX_URL
# python3-venv: setup.sh makes .venv with the image's python3
RUN apt-get update \
    && apt-get install -y --no-install-recommends python3-venv \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /adnode_ros
COPY . .
RUN bash scripts/setup.sh && rm -rf /root/.cache/pip
RUN cd ros2_ws && ../.venv/bin/colcon build --event-handlers console_direct- \
    && rm -rf build log

# The venv first on PATH (adnode, the node executables); the colcon install and the venv
# prefix in the ament index (the PyPI wheels set none; docs/architecture.md "Environment facts").
ENV PATH=/adnode_ros/.venv/bin:$PATH \
    AMENT_PREFIX_PATH=/adnode_ros/ros2_ws/install/adnode_ros:/adnode_ros/.venv \
    MUJOCO_GL=egl
# No /ros_entrypoint.sh: the nodes run on the venv's rclpy, as in CI. For ros2 run/launch,
# source /opt/ros/jazzy/setup.bash and ros2_ws/install/setup.bash in the container first.
ENTRYPOINT []
CMD ["adnode", "graph", "sim_diffdrive"]
