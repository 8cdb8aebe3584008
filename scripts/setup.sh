#!/usr/bin/env bash
# Set up everything on a fresh machine: system GL libraries for headless MuJoCo rendering
# (if missing), a venv with torch 2.13.0 (CPU, from local disk), the ROS 2 Jazzy wheels and
# the other requirements, and the adnode_ros package (editable).
set -euo pipefail
cd "$(dirname "$0")/.."

if ! ldconfig -p 2>/dev/null | grep -q "libEGL.so.1"; then
  if command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libegl1 libegl-mesa0 \
      libgl1-mesa-dri libgbm1 >/dev/null
  else
    echo "warning: libEGL not found; install libegl1 + libegl-mesa0 for camera rendering" >&2
  fi
fi
# `ip` (iproute2): the split-graph test's network namespaces (tests/system/test_graph_split.py,
# root only; it skips without).
if ! command -v ip >/dev/null; then
  if command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq iproute2 >/dev/null
  else
    echo "note: no ip command (iproute2); the network-namespace graph test will skip" >&2
  fi
fi

PYTHON=${PYTHON:-python3.11}
command -v "$PYTHON" >/dev/null || PYTHON=python3
[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
PIP=(.venv/bin/python -m pip --disable-pip-version-check -q)
# torch first and pinned: any other spec may pull a multi-GB CUDA build.
"${PIP[@]}" install torch==2.13.0 2>&1 | grep -v "^WARNING: Location" || true
"${PIP[@]}" install -r requirements.txt 2>&1 | grep -v "^WARNING: Location" || true
"${PIP[@]}" install -e src/adnode_ros 2>&1 | grep -v "^WARNING: Location" || true
# ADNODE_BENCH=1: the benchmark extra (pytorch_mppi, compared against by `adnode bench planner`)
if [ "${ADNODE_BENCH:-0}" = 1 ]; then
  "${PIP[@]}" install pytorch-mppi==0.9.1 2>&1 | grep -v "^WARNING: Location" || true
fi
.venv/bin/python -c "import torch, rclpy, mujoco, adnode_ros; assert torch.__version__.startswith('2.13.0')"
echo "setup done: $(.venv/bin/python -c 'import torch; print("torch", torch.__version__)')"
