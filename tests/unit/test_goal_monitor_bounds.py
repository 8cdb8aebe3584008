"""goal_monitor's table bounds (Table 4's edge rule on hardware and the stand-in): a position
outside ``bounds`` decides the episode; bad bounds are refused with the values named."""

from __future__ import annotations

import numpy as np
import pytest
from adnode_ros.nodes.goal_monitor import GoalMonitorSettings


def test_a_position_outside_the_bounds_is_outside():
    s = GoalMonitorSettings(robot="sphero", bounds=(-1.0, 1.0, -0.5, 0.5))
    assert not s.outside(np.array([0.99, -0.49, 1.0, 0.0, 0, 0, 0]))
    assert s.outside(np.array([1.01, 0.0, 1.0, 0.0, 0, 0, 0]))
    assert s.outside(np.array([0.0, -0.51, 1.0, 0.0, 0, 0, 0]))
    assert not GoalMonitorSettings().outside(np.array([50.0, 50.0, 0, 0, 0, 0]))   # no bounds


@pytest.mark.parametrize("bounds", [(1.0, -1.0, 0.0, 1.0), (0.0, 1.0, 0.5, 0.5), (0.0, 1.0)])
def test_bad_bounds_are_refused(bounds):
    with pytest.raises(ValueError, match="bounds must be"):
        GoalMonitorSettings(bounds=bounds)
