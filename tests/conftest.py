"""Shared pytest set-up: every test run gets its own ROS domain and stays on localhost, so
parallel runs never see each other (docs/architecture.md, "Environment facts")."""

from __future__ import annotations

import os
import random

import pytest

os.environ.setdefault("ROS_DOMAIN_ID", str(random.Random(os.getpid()).randint(1, 100)))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture()
def domain(request) -> int:
    """A ROS domain of this test alone: a free one in 201..232 (conftest's per-run domains use
    1..100; other runs on a shared machine are probed for, tests/ros_testing.py)."""
    from ros_testing import free_domain

    return free_domain(random.Random(f"{os.getpid()}-{request.node.name}"))


def pytest_configure(config) -> None:
    config.addinivalue_line("markers", "slow: starts processes or builds (tests/system); "
                            "-m \"not slow\" leaves them out")
