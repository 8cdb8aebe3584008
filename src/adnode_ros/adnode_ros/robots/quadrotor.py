"""Quadrotor (DATT-style rigid body): state [p (3, m), v (3, m/s, world), q (4, [w, x, y, z])],
action [u_f = f_Σ − m·g (N), ω_roll, ω_pitch, ω_yaw (rad/s, body)], dt = 0.02 s."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adnode_ros.robots.frames import quat_wxyz_to_rotmat
from adnode_ros.robots.spec import RobotSpec

DT = 0.02
GRAVITY = 9.81
ENV_FACTOR_LABELS = ("wind_x", "wind_y", "wind_z")


@dataclass(frozen=True)
class QuadrotorParams:
    """Physical parameters (paper appendix / DATT) and the 500 Hz body-rate PI loop.

    mass (kg); inertia diag(J) (kg·m²); arm: motor distance from the centre (m, X layout);
    yaw_coeff: yaw torque per unit motor thrust (m); motor_min / motor_max: per-motor thrust
    limits (N); substeps per control step; kp_rate (1/s) and ki_rate (1/s²): per-axis PI gains
    of τ = J ⊙ (kp ⊙ e + ki ⊙ ∫e), e = ω_des − ω (tuned in ``sim/quadrotor``: a 5 rad/s roll
    step reaches 90 % in about 0.04 s with about 3 % overshoot).
    """

    mass: float = 1.0
    inertia: tuple[float, float, float] = (0.005, 0.005, 0.009)
    arm: float = 0.1
    yaw_coeff: float = 0.01
    motor_min: float = 0.0
    motor_max: float = 12.0
    substeps: int = 10
    kp_rate: tuple[float, float, float] = (60.0, 60.0, 30.0)
    ki_rate: tuple[float, float, float] = (100.0, 100.0, 50.0)


def state_to_odom(state: np.ndarray):
    s = np.asarray(state, dtype=float)
    p, v, q = s[0:3], s[3:6], s[6:10]
    rot = quat_wxyz_to_rotmat(q)
    quat_xyzw = np.array([q[1], q[2], q[3], q[0]])
    return p.copy(), quat_xyzw, rot.T @ v, np.zeros(3)


def odom_to_state(position, quat_xyzw, lin_body, ang_body) -> np.ndarray:
    q = np.array([quat_xyzw[3], quat_xyzw[0], quat_xyzw[1], quat_xyzw[2]], dtype=float)
    q = q / np.linalg.norm(q)
    v = quat_wxyz_to_rotmat(q) @ np.asarray(lin_body, dtype=float)
    return np.concatenate([np.asarray(position, dtype=float), v, q])


SPEC = RobotSpec(
    name="quadrotor",
    state_labels=("px", "py", "pz", "vx", "vy", "vz", "qw", "qx", "qy", "qz"),
    action_labels=("u_f", "omega_roll", "omega_pitch", "omega_yaw"),
    action_low=(-9.8, -20.0, -20.0, -2.0),
    action_high=(30.0, 20.0, 20.0, 2.0),
    safe_action=(0.0, 0.0, 0.0, 0.0),
    dt=DT,
    env_factor_labels=ENV_FACTOR_LABELS,
    history_len=10,
    command_fields=("linear.z", "angular.x", "angular.y", "angular.z"),
    command_topic="/cmd",
    state_to_odom=state_to_odom,
    odom_to_state=odom_to_state,
    quaternion_slice=(6, 10),
    invariant_indices=(0, 1, 2),
    position_indices=(0, 1, 2),
)
