"""Each critic's own weights (control/mppi/critics.py), one frozen section of MPPISettings per
critic: the ROS parameters ``goal_critic.*``, ``path_critic.*``, ``quadrotor_critic.*`` and
``msd_critic.*`` of the ``mppi_planner`` node, as nav2's MPPI controller namespaces each
critic's parameters by its name. A task reads only its critic's section
(control/tasks.make_critic); a preset file sets only the section of its task's critic. The
defaults are the diff-drive goal and path presets', the quadrotor's and the
mass-spring-damper's (control/mppi/settings.py says why each value).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from adnode_ros.settings import setting


def _check(weights: object) -> None:
    """ValueError on a negative weight or a radius that is not positive."""
    for f in dataclasses.fields(weights):
        value = getattr(weights, f.name)
        if f.name.endswith("radius") and not value > 0.0:
            raise ValueError(f"{f.name} must be > 0, got {value}")
        if not value >= 0.0:
            raise ValueError(f"cost weights must be >= 0, got {f.name} = {value}")


@dataclass(frozen=True)
class GoalWeights:
    """J1, planar goal reaching (GoalCritic)."""

    w_velocity: float = setting(1.0, "w_v, weight of the squared speed error (s²/m²)")
    w_heading: float = setting(0.5, "w_θ, weight of the squared wrapped heading error "
                               "(1/rad²)")
    goal_speed: float = setting(0.6, "reference speed far from the goal, m/s")
    slow_radius: float = setting(0.3, "distance (m) inside which the reference speed falls "
                                 "linearly to zero at the goal")
    heading_fade_radius: float = setting(0.05, "distance (m) inside which the heading weight "
                                         "falls linearly to zero at the goal")

    def __post_init__(self) -> None:
        _check(self)


@dataclass(frozen=True)
class PathWeights:
    """J2, planar path tracking (PathCritic)."""

    w_position: float = setting(100.0, "w_p, weight of the squared position error (1/m²)")
    w_velocity: float = setting(1.0, "w_v, weight of the squared speed error (s²/m²)")
    w_heading: float = setting(0.5, "w_θ, weight of the squared wrapped heading error "
                               "(1/rad²)")
    path_speed: float = setting(0.3, "reference speed v_ref along the path, m/s")

    def __post_init__(self) -> None:
        _check(self)


@dataclass(frozen=True)
class QuadrotorWeights:
    """J3 and a velocity term, quadrotor hover and circle (QuadrotorCritic)."""

    w_position: float = setting(10.0, "w_p, weight of the squared position error (1/m²)")
    w_quaternion: float = setting(5.0, "w_q, weight of 1 − (qᵀq_ref)²")
    w_velocity: float = setting(0.3, "w_v, weight of ‖v − v_ref‖² (s²/m²; 0: the paper's J3)")

    def __post_init__(self) -> None:
        _check(self)


@dataclass(frozen=True)
class MSDWeights:
    """The mass-spring-damper's cost (MSDCritic)."""

    w_position: float = setting(100.0, "w_p, weight of the squared position error (1/m²)")
    w_velocity: float = setting(1.0, "w_v, weight of the squared velocity (s²/m²)")

    def __post_init__(self) -> None:
        _check(self)
