"""System tests start processes, record and replay bags and build with colcon: every one is
marked ``slow`` (``pytest -m "not slow"`` leaves them out). Their shared helpers (a free ROS
domain, spinning until a condition, waiting for a log line) are tests/ros_testing.py; the one
``domain`` fixture is tests/conftest.py's."""

from __future__ import annotations

from pathlib import Path

import pytest

HERE = Path(__file__).parent


def pytest_collection_modifyitems(config, items) -> None:
    for item in items:
        if HERE in Path(item.fspath).parents:
            item.add_marker(pytest.mark.slow)
