"""Batched MPPI in torch over the one dynamics interface, split as nav2_mppi_controller is:
settings, noise, motion model, critics (the paper's costs J1, J2, J3 and the mass-spring-damper
cost) and the optimiser.

    settings = MPPISettings.preset("diffdrive_goal")
    planner = MPPI(settings, DynamicsMotionModel(model), GoalCritic.from_settings(settings, (0, 0)))
    planner.reset()                       # episode start
    result = planner.plan(state, z)       # z [1, nz] computed once per step
    result.action, result.trajectory      # [nu], [H+1, nx]
"""

from adnode_ros.control.mppi.critics import (
    Critic,
    GoalCritic,
    MSDCritic,
    PathCritic,
    PlanarLayout,
    QuadrotorCritic,
)
from adnode_ros.control.mppi.motion_model import (
    DynamicsMotionModel,
    FunctionMotionModel,
    MotionModel,
)
from adnode_ros.control.mppi.noise import GaussianNoise
from adnode_ros.control.mppi.optimizer import MPPI, NoiseSource, PlanResult, plan_batch
from adnode_ros.control.mppi.settings import NODE_NAME, PRESETS, MPPISettings

__all__ = [
    "MPPI",
    "NODE_NAME",
    "PRESETS",
    "Critic",
    "DynamicsMotionModel",
    "FunctionMotionModel",
    "GaussianNoise",
    "GoalCritic",
    "MPPISettings",
    "MSDCritic",
    "MotionModel",
    "NoiseSource",
    "PathCritic",
    "PlanResult",
    "PlanarLayout",
    "QuadrotorCritic",
    "plan_batch",
]
