"""Shared pytest set-up: every test run gets its own ROS domain and stays on localhost, so
parallel runs never see each other (docs/architecture.md, "Environment facts")."""

from __future__ import annotations

import os
import random

os.environ.setdefault("ROS_DOMAIN_ID", str(random.Random(os.getpid()).randint(1, 100)))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("MUJOCO_GL", "egl")
