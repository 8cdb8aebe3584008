"""Differential-drive robot (MuJoCo): state [x, y, θ, ẋ, ẏ, ω] (m, rad, m/s, rad/s, world
frame), action [u_forward (m/s), u_turn (input of the PID's heading terms)], dt = 0.04 s."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adnode_ros.robots.frames import quat_xyzw_to_yaw, yaw_to_quat_xyzw
from adnode_ros.robots.spec import RobotSpec

DT = 0.04
FRICTION_LABELS = ("sliding", "torsional", "rolling")
ENV_FACTOR_LABELS = tuple(f"{side}_{k}" for side in ("left", "right") for k in FRICTION_LABELS)
NON_SLIPPERY = (2.0, 0.005, 0.0)
SLIPPERY = (0.7, 0.04, 0.01)


@dataclass(frozen=True)
class PIDGains:
    """Low-level controller of the paper's appendix: velocity PI + heading PD, torques in N·m.

    u_left  = kp_v e_v + ki_v Σ e_v dt − (kp_h u_turn + kd_h Δu_turn / dt)
    u_right = kp_v e_v + ki_v Σ e_v dt + (kp_h u_turn + kd_h Δu_turn / dt)
    Signs follow REP-103 (positive u_turn turns counter-clockwise); the paper prints the mirror
    image. ``integral_limit`` bounds |Σ e_v dt| (anti wind-up, m).
    """

    kp_v: float = 0.4
    ki_v: float = 0.8
    kp_h: float = 0.06
    kd_h: float = 0.0
    integral_limit: float = 0.5
    torque_limit: float = 0.5


def state_to_odom(state: np.ndarray):
    x, y, th, vx, vy, w = np.asarray(state, dtype=float)
    c, s = np.cos(th), np.sin(th)
    lin = np.array([c * vx + s * vy, -s * vx + c * vy, 0.0])
    return np.array([x, y, 0.0]), yaw_to_quat_xyzw(th), lin, np.array([0.0, 0.0, w])


def odom_to_state(position, quat_xyzw, lin_body, ang_body) -> np.ndarray:
    th = quat_xyzw_to_yaw(np.asarray(quat_xyzw, dtype=float))
    c, s = np.cos(th), np.sin(th)
    vbx, vby = lin_body[0], lin_body[1]
    return np.array([position[0], position[1], th, c * vbx - s * vby, s * vbx + c * vby,
                     ang_body[2]])


SPEC = RobotSpec(
    name="diffdrive",
    state_labels=("x", "y", "theta", "vx", "vy", "omega"),
    action_labels=("u_forward", "u_turn"),
    action_low=(-1.0, -1.0),
    action_high=(1.0, 1.0),
    safe_action=(0.0, 0.0),
    dt=DT,
    env_factor_labels=ENV_FACTOR_LABELS,
    history_len=5,
    command_fields=("linear.x", "angular.z"),
    command_topic="/cmd_vel",
    state_to_odom=state_to_odom,
    odom_to_state=odom_to_state,
    angle_indices=(2,),
)
