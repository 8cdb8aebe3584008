"""Mass-spring-damper: state [x (m), ẋ (m/s)], action [F (N)], dt = 0.05 s, k = 5 N/m,
b = 1 N·s/m; the mass (kg) is the environment factor."""

from __future__ import annotations

import numpy as np

from adnode_ros.robots.spec import RobotSpec

DT = 0.05
SPRING_K = 5.0
DAMPING_B = 1.0
TRAIN_MASS_RANGE = (2.0, 8.0)
#: Test regimes: lists of (low, high) mass intervals in kg.
MASS_REGIMES = {
    "standard": ((2.0, 8.0),),
    "moderate": ((1.0, 2.0), (8.0, 10.0)),
    "extreme": ((0.5, 1.0), (10.0, 12.0)),
}


def state_to_odom(state: np.ndarray):
    x, v = np.asarray(state, dtype=float)
    return (np.array([x, 0.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0]), np.array([v, 0.0, 0.0]),
            np.zeros(3))


def odom_to_state(position, quat_xyzw, lin_body, ang_body) -> np.ndarray:
    return np.array([position[0], lin_body[0]], dtype=float)


SPEC = RobotSpec(
    name="msd",
    state_labels=("x", "v"),
    action_labels=("force",),
    action_low=(-20.0,),
    action_high=(20.0,),
    safe_action=(0.0,),
    dt=DT,
    env_factor_labels=("mass",),
    history_len=5,
    command_fields=("linear.x",),
    command_topic="/cmd",
    state_to_odom=state_to_odom,
    odom_to_state=odom_to_state,
    position_indices=(0,),
)
