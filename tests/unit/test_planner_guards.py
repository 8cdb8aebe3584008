"""The planner core's input guards without ROS: a position jump no robot makes within an
episode gives the safe command (an outlier only once, a real relocation only on its first
message), a new episode forgets the reference, and goals / paths outside the arena are refused."""

from __future__ import annotations

import numpy as np
import pytest
from adnode_ros.control.mppi import MPPISettings
from adnode_ros.control.planner_core import (
    JumpGuard,
    PlannerCore,
    PlannerNodeSettings,
    check_goal,
)
from adnode_ros.control.tasks import make_critic
from adnode_ros.dynamics import create_model
from adnode_ros.robots import get_robot

SPEC = get_robot("diffdrive")
STEP_NS = 40_000_000
STATE = np.array([0.2, -0.1, 0.5, 0.1, 0.05, 0.0])
JUMP = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])


def test_an_outlier_is_flagged_once_and_a_relocation_only_on_its_first_message():
    guard = JumpGuard(SPEC, 0.25)
    assert guard.check(STATE) == ""
    assert "jumped 1.000 m" in guard.check(STATE + JUMP)            # the outlier
    assert guard.check(STATE + [0.01, 0, 0, 0, 0, 0]) == ""         # back near the last good
    assert guard.check(STATE + JUMP) != ""                          # a relocation: flagged once
    assert guard.check(STATE + JUMP + [0.01, 0, 0, 0, 0, 0]) == ""  # ... then followed
    assert guard.flagged == 2
    guard.reset()
    assert guard.check(STATE - 3 * JUMP) == ""                      # new episode: no reference
    assert JumpGuard(SPEC, 0.0).check(STATE) == "" and \
        JumpGuard(SPEC, 0.0).check(STATE + 5 * JUMP) == ""          # 0 disables


def test_the_core_holds_the_safe_command_on_a_jump_and_forgets_it_at_an_episode_start():
    settings = MPPISettings.preset("diffdrive_goal", num_samples=16, horizon=3)
    core = PlannerCore(settings, create_model("diffdrive", "adnode_p2"),
                       make_critic(settings, "goal", (0.0, 0.0)), max_odom_jump_m=0.25)
    z = np.zeros(8)
    assert core.command(0, STATE, z, True).source == "plan"
    jumped = core.command(STEP_NS, STATE + JUMP, z, True)
    assert jumped.source == "safe" and "jumped" in jumped.reason
    assert tuple(jumped.action) == SPEC.safe_action
    assert core.command(2 * STEP_NS, STATE, z, True).source == "plan"
    # a stamp gap > 3·dt is a new episode: a start far away is no jump
    assert core.command(10 * STEP_NS, STATE + JUMP, z, True).source == "plan"


@pytest.mark.parametrize(("points", "words"), [
    ((1.5, 0.0), "outside the arena"), ((0.0, -1.01), "outside the arena"),
    ((float("nan"), 0.0), "not finite"), ((0.0, float("inf")), "not finite"),
    ([[0.0, 0.0], [0.5, 2.0]], "outside the arena")])
def test_goals_and_paths_outside_the_arena_are_refused(points, words):
    with pytest.raises(ValueError, match=words):
        check_goal(points, 1.0, "goal")


def test_goals_inside_the_arena_pass_and_the_goal_parameter_is_checked():
    check_goal((1.0, -1.0), 1.0, "goal")
    check_goal([[0.0, 0.0], [0.9, 0.4]], 1.0, "path")
    with pytest.raises(ValueError, match="parameter goal .* outside the arena"):
        PlannerNodeSettings(goal=(0.0, 3.0))
    with pytest.raises(ValueError, match="max_odom_jump_m"):
        PlannerNodeSettings(max_odom_jump_m=-1.0)
    assert PlannerNodeSettings(goal=(0.0, 3.0), goal_limit_m=5.0).goal == (0.0, 3.0)
