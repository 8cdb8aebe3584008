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
    with e_v = u_forward − v (m/s, v the forward body speed), evaluated once per control step and
    held over its MuJoCo substeps. Signs follow REP-103 (positive u_turn turns counter-clockwise);
    the paper prints the mirror image. ``integral_limit`` bounds |Σ e_v dt| (anti wind-up, m);
    ``torque_limit`` bounds each wheel torque (N·m).

    Why these values (sim/assets/diffdrive.xml: wheel radius 0.05 m, track 0.18 m, 2.5 kg, wheel
    hinge damping 0.1 N·m·s/rad): the hinge damping dominates the drive, so a wheel torque τ
    holds about v = τ·0.05/0.1 = 0.5 τ m/s. kp_v = 1 with ki_v = 4 reaches 90 % of a 0.5 m/s
    command in about 1.3 s from rest, leaving room for the paper's effect (the slippery set's rolling friction
    visibly shortens the path) without overshoot; ki_v·integral_limit = 2 N·m holds 1 m/s, the
    top speed. kp_h = 1.2 turns in place at about 4.5 rad/s (non-slippery) and 1.5 rad/s
    (slippery, whose torsional friction resists) at |u_turn| = 1; kd_h adds a small kick on
    changes of u_turn. torque_limit = 3 leaves 1 N·m over the 1 m/s holding torque.
    """

    kp_v: float = 1.0
    ki_v: float = 4.0
    kp_h: float = 1.2
    kd_h: float = 0.01
    integral_limit: float = 0.5
    torque_limit: float = 3.0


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
    invariant_indices=(0, 1),
    planar_velocity=(3, 4, 2),
)
