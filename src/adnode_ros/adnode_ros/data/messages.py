"""ROS-free adapters between arrays and ROS 2 messages (rosbags Jazzy typestore objects).

Two layers:

* field-level helpers on plain arrays (``state_to_odom_fields``, ``action_to_twist_fields``,
  ``env_to_joint_fields``, ``latent_to_joint_fields`` and their inverses), which the rclpy nodes
  reuse with their own message classes;
* typestore helpers that build / read ``nav_msgs/msg/Odometry``, ``geometry_msgs/msg/Twist``,
  ``geometry_msgs/msg/TwistStamped`` and ``sensor_msgs/msg/JointState`` objects for bags.

Conventions (docs/architecture.md, "Frames, messages and rates"): odometry is REP-105
(``frame_id`` ``odom``,
``child_frame_id`` ``base_link``, twist in ``base_link``), stamps are integer nanoseconds of sim
(or wall) time, stamped vectors are JointState with ``name`` = labels and ``position`` = values.
Every function raises ``ValueError`` on NaN/Inf, wrong sizes or wrong labels, and on an odometry
orientation that is not a unit quaternion (:class:`QuaternionError`, norm outside 1 ± 1e-3).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from adnode_ros.robots import RobotSpec
from adnode_ros.stamps import NS_PER_S

ODOMETRY = "nav_msgs/msg/Odometry"
TWIST = "geometry_msgs/msg/Twist"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
JOINT_STATE = "sensor_msgs/msg/JointState"

GROUND_TRUTH_TOPIC = "/sim/ground_truth"
ODOM_TOPIC = "/robot/odom"
ENV_TOPIC = "/sim/env_factors"
CMD_APPLIED_TOPIC = "/cmd_applied"
LATENT_TOPIC = "/robot/latent"

ODOM_FRAME = "odom"
BASE_FRAME = "base_link"
HISTORY_COMPLETE_LABEL = "history_complete"
#: An odometry orientation whose norm is further than this from 1 is rejected (not a rotation).
QUATERNION_NORM_TOLERANCE = 1e-3
#: An accepted quaternion is renormalised only if its norm is further than this from 1 (closer,
#: the yaw changes by < 1e-9 rad; so unit quaternions read bit for bit as before).
RENORMALISE_ABOVE = 1e-9

#: The six Twist components in the order [linear.x, .y, .z, angular.x, .y, .z]; a robot's
#: ``spec.command_fields`` names which of them carry its action components.
TWIST_FIELDS = ("linear.x", "linear.y", "linear.z", "angular.x", "angular.y", "angular.z")


@lru_cache(maxsize=1)
def jazzy_typestore() -> Typestore:
    """The rosbags ROS 2 Jazzy typestore (cached)."""
    return get_typestore(Stores.ROS2_JAZZY)


def _finite_vector(name: str, values: Any, size: int | None = None) -> np.ndarray:
    """``values`` as a float64 vector; ValueError if not 1-D, not ``size`` long or not finite."""
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 1 or (size is not None and v.shape[0] != size):
        want = f"[{size}]" if size is not None else "a vector"
        raise ValueError(f"{name}: expected shape {want}, got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} contains NaN or Inf: {v.tolist()}")
    return v


# ---------------------------------------------------------------------------------------------
# stamps


#: The latest stamp builtin_interfaces/Time holds (sec is an int32), ns.
MAX_STAMP_NS = (2**31 - 1) * NS_PER_S + NS_PER_S - 1


def stamp_to_sec_nanosec(stamp_ns: int) -> tuple[int, int]:
    """Split a stamp in ns into (sec, nanosec) as in ``builtin_interfaces/Time``; ValueError
    outside [0, :data:`MAX_STAMP_NS`]."""
    stamp_ns = int(stamp_ns)
    if not 0 <= stamp_ns <= MAX_STAMP_NS:
        raise ValueError(f"stamp must be >= 0 and <= {MAX_STAMP_NS} ns (builtin_interfaces/"
                         f"Time's range), got {stamp_ns}")
    return stamp_ns // NS_PER_S, stamp_ns % NS_PER_S


def valid_sec_nanosec(sec: int, nanosec: int) -> bool:
    """Whether a received (sec, nanosec) is a time (sec >= 0, nanosec < 1e9) that can be
    stamped back onto messages."""
    return sec >= 0 and nanosec < NS_PER_S


def sec_nanosec_to_stamp(sec: int, nanosec: int) -> int:
    """Join ``builtin_interfaces/Time`` (sec, nanosec) into a stamp in ns."""
    return int(sec) * NS_PER_S + int(nanosec)


def header_stamp_ns(msg: Any) -> int:
    """The ``header.stamp`` of a stamped message, in ns."""
    return sec_nanosec_to_stamp(msg.header.stamp.sec, msg.header.stamp.nanosec)


# ---------------------------------------------------------------------------------------------
# field-level helpers (plain arrays; the rclpy nodes use these)


@dataclass(frozen=True)
class OdomFields:
    """The numeric content of a REP-105 Odometry message.

    position [3] m in ``odom``; orientation [4] quaternion x, y, z, w (``base_link`` in
    ``odom``); linear [3] m/s and angular [3] rad/s, both in ``base_link``.
    """

    position: np.ndarray
    orientation: np.ndarray
    linear: np.ndarray
    angular: np.ndarray


def state_to_odom_fields(spec: RobotSpec, state: Any, checked: bool = True) -> OdomFields:
    """Odometry fields of a state [nx] (via ``spec.state_to_odom``). ``checked``: ValueError
    on a state or fields that are not finite and QuaternionError on an orientation that is not
    a unit quaternion (the bags); unchecked, the fields are the state's as they are (the live
    graph's odometry: its receivers check, so a NaN state reaches the planner, which answers
    with the safe command)."""
    if not checked:
        return OdomFields(*(np.asarray(v, dtype=np.float64)
                            for v in spec.state_to_odom(np.asarray(state, dtype=np.float64))))
    s = _finite_vector(f"{spec.name} state {spec.state_labels}", state, spec.nx)
    with np.errstate(all="ignore"):   # overflow shows as non-finite fields, checked below
        fields = OdomFields(*(np.asarray(v, dtype=np.float64)
                              for v in spec.state_to_odom(s)))
    if not all(np.all(np.isfinite(v)) for v in dataclasses.astuple(fields)):
        raise ValueError(f"{spec.name} state {s.tolist()} gives non-finite odometry fields")
    unit_quaternion(f"{spec.name} state {s.tolist()}: orientation", fields.orientation)
    return fields


class QuaternionError(ValueError):
    """An orientation that is not a unit quaternion (non-finite, zero, or a norm outside
    1 ± ``QUATERNION_NORM_TOLERANCE``); the message says which and gives the values."""


def unit_quaternion(name: str, values: Any) -> np.ndarray:
    """``values`` [4] as a float64 quaternion, checked to be a unit one: QuaternionError if it
    is not 4 long, not finite, zero, or its norm is outside 1 ± ``QUATERNION_NORM_TOLERANCE``
    (the order of the components, xyzw or wxyz, does not matter here). An accepted one is
    returned divided by its norm where that differs from 1 by more than ``RENORMALISE_ABOVE``."""
    q = np.asarray(values, dtype=np.float64)
    if q.shape != (4,):
        raise QuaternionError(f"{name}: expected shape [4], got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise QuaternionError(f"{name} contains NaN or Inf: {q.tolist()}")
    norm = float(np.linalg.norm(q))
    if norm == 0.0:
        raise QuaternionError(f"{name} is a zero quaternion")
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise QuaternionError(f"{name} {q.tolist()} is not a unit quaternion: norm {norm:.6g} "
                              f"is outside 1 ± {QUATERNION_NORM_TOLERANCE:g}")
    if abs(norm - 1.0) > RENORMALISE_ABOVE:
        q = q / norm
    return q


def odom_fields_to_state(spec: RobotSpec, position: Any, orientation: Any, linear: Any,
                         angular: Any, checked: bool = True) -> np.ndarray:
    """State [nx] from odometry fields (position [3], quaternion xyzw [4], twist in base_link
    [3] + [3]); ValueError on NaN/Inf or wrong sizes, QuaternionError (a ValueError) on an
    orientation that is not a unit quaternion (see :func:`unit_quaternion`). Unchecked
    (``checked=False``, for nodes that only observe), NaN and Inf pass through."""
    if not checked:
        return np.asarray(spec.odom_to_state(*(np.asarray(v, dtype=np.float64) for v in (
            position, orientation, linear, angular))), dtype=np.float64)
    q = unit_quaternion("odometry orientation (x, y, z, w)", orientation)
    p = _finite_vector("odometry position", position, 3)
    lin = _finite_vector("odometry linear velocity", linear, 3)
    ang = _finite_vector("odometry angular velocity", angular, 3)
    state = np.asarray(spec.odom_to_state(p, q, lin, ang), dtype=np.float64)
    if not np.all(np.isfinite(state)):   # e.g. an overflow in the frame conversion
        raise ValueError(f"odometry gives a non-finite {spec.name} state {state.tolist()}")
    return state


def state_positions(spec: RobotSpec, states: Any) -> np.ndarray:
    """Positions in ``odom`` [..., 3] (m) of states [..., nx], as ``state_to_odom`` gives
    them, for many states at once (``spec.position_indices``; the other axes zero)."""
    x = np.asarray(states, dtype=np.float64)
    out = np.zeros((*x.shape[:-1], 3))
    out[..., :len(spec.position_indices)] = x[..., list(spec.position_indices)]
    return out


#: Colours (r, g, b) of the cheapest and the dearest rollout of a step; between them linearly.
ROLLOUT_COLOURS = ((0.1, 0.8, 0.2), (0.9, 0.15, 0.1))


def rollout_colours(costs: Any) -> np.ndarray:
    """RGB [K, 3] of rollouts with ``costs`` [K]: green for the cheapest, red for the dearest,
    linear in cost between them (all green when the costs are equal or not finite)."""
    c = np.asarray(costs, dtype=np.float64)
    lo, hi = (np.min(c), np.max(c)) if c.size and np.all(np.isfinite(c)) else (0.0, 0.0)
    t = (c - lo) / (hi - lo) if hi > lo else np.zeros_like(c)
    t = np.nan_to_num(np.clip(t, 0.0, 1.0))
    a, b = (np.asarray(v) for v in ROLLOUT_COLOURS)
    return a + t[:, None] * (b - a)


def twist_slots(spec: RobotSpec) -> list[int]:
    """Indices into ``TWIST_FIELDS`` of the action components (from ``spec.command_fields``)."""
    fields = spec.command_fields
    if len(fields) != spec.nu or not set(fields) <= set(TWIST_FIELDS):
        raise ValueError(f"{spec.name}: command_fields {fields} must name one Twist field of "
                         f"{TWIST_FIELDS} per action component {spec.action_labels}")
    return [TWIST_FIELDS.index(f) for f in fields]


def action_to_twist_fields(spec: RobotSpec, action: Any) -> tuple[np.ndarray, np.ndarray]:
    """(linear [3], angular [3]) of the Twist carrying an action [nu] (unused components 0)."""
    a = _finite_vector(f"{spec.name} action {spec.action_labels}", action, spec.nu)
    twist = np.zeros(len(TWIST_FIELDS))
    twist[twist_slots(spec)] = a
    return twist[:3], twist[3:]


def twist_fields_to_action(spec: RobotSpec, linear: Any, angular: Any) -> np.ndarray:
    """Action [nu] from a Twist's linear [3] and angular [3] components."""
    twist = np.concatenate([_finite_vector("twist linear", linear, 3),
                            _finite_vector("twist angular", angular, 3)])
    return twist[twist_slots(spec)]


def env_to_joint_fields(spec: RobotSpec, env: Any) -> tuple[list[str], np.ndarray]:
    """(name, position) of the ``/sim/env_factors`` JointState for env factors [ne]."""
    e = _finite_vector(f"{spec.name} env factors {spec.env_factor_labels}", env, spec.ne)
    return list(spec.env_factor_labels), e


def joint_fields_to_env(spec: RobotSpec, names: Sequence[str], positions: Any) -> np.ndarray:
    """Env factors [ne] in ``spec.env_factor_labels`` order from a JointState's name/position
    (any order of the same labels); ValueError on missing, extra or duplicated labels."""
    names = list(names)
    p = _finite_vector("env factor values", positions, len(names))
    expected = list(spec.env_factor_labels)
    if sorted(names) != sorted(expected):
        raise ValueError(f"{spec.name}: env factor labels {names} do not match {expected}")
    index = {n: i for i, n in enumerate(names)}
    return p[[index[n] for n in expected]]


def latent_labels(nz: int) -> list[str]:
    """JointState names of ``/robot/latent``: ``z0`` … ``z{nz-1}``, ``history_complete``."""
    return [f"z{i}" for i in range(nz)] + [HISTORY_COMPLETE_LABEL]


def latent_to_joint_fields(z: Any, history_complete: bool) -> tuple[list[str], np.ndarray]:
    """(name, position) of ``/robot/latent``: position = z [nz] then 1.0 or 0.0."""
    zv = _finite_vector("latent z", z)
    return latent_labels(len(zv)), np.append(zv, 1.0 if history_complete else 0.0)


def joint_fields_to_latent(names: Sequence[str], positions: Any,
                           nz: int | None = None) -> tuple[np.ndarray, bool]:
    """(z [nz], history_complete) from ``/robot/latent`` name/position; ``nz`` checks the size."""
    names = list(names)
    p = _finite_vector("latent values", positions, len(names))
    n = len(names) - 1
    if n < 0 or names != latent_labels(n) or (nz is not None and n != nz):
        want = latent_labels(nz) if nz is not None else "z0 … z{nz-1}, history_complete"
        raise ValueError(f"latent labels {names} do not match {want}")
    if p[-1] not in (0.0, 1.0):
        raise ValueError(f"latent history_complete must be 0.0 or 1.0, got {p[-1]}")
    return p[:-1], bool(p[-1] == 1.0)


# ---------------------------------------------------------------------------------------------
# typestore messages (bags)


def command_msgtype(spec: RobotSpec) -> str:
    """Message type of the robot's command topic: Twist on ``/cmd_vel``, else TwistStamped."""
    return TWIST if spec.command_topic == "/cmd_vel" else TWIST_STAMPED


def header_msg(stamp_ns: int, frame_id: str, ts: Typestore) -> Any:
    """std_msgs/Header stamped ``stamp_ns`` (ns) in ``frame_id``."""
    sec, nanosec = stamp_to_sec_nanosec(stamp_ns)
    return ts.types["std_msgs/msg/Header"](
        stamp=ts.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec),
        frame_id=frame_id)


def _vector3(v: np.ndarray, ts: Typestore) -> Any:
    return ts.types["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _twist(linear: np.ndarray, angular: np.ndarray, ts: Typestore) -> Any:
    return ts.types[TWIST](linear=_vector3(linear, ts), angular=_vector3(angular, ts))


def _check_type(msg: Any, msgtype: str) -> None:
    got = getattr(msg, "__msgtype__", type(msg).__name__)
    if got != msgtype:
        raise ValueError(f"expected a {msgtype} message, got {got}")


def state_to_odometry(spec: RobotSpec, state: Any, stamp_ns: int,
                      typestore: Typestore | None = None) -> Any:
    """``nav_msgs/msg/Odometry`` (REP-105, zero covariances) for a state [nx] at ``stamp_ns``."""
    ts = typestore or jazzy_typestore()
    f = state_to_odom_fields(spec, state)
    pose = ts.types["geometry_msgs/msg/Pose"](
        position=ts.types["geometry_msgs/msg/Point"](
            x=float(f.position[0]), y=float(f.position[1]), z=float(f.position[2])),
        orientation=ts.types["geometry_msgs/msg/Quaternion"](
            x=float(f.orientation[0]), y=float(f.orientation[1]), z=float(f.orientation[2]),
            w=float(f.orientation[3])))
    covariance = np.zeros(36, dtype=np.float64)
    return ts.types[ODOMETRY](
        header=header_msg(stamp_ns, ODOM_FRAME, ts),
        child_frame_id=BASE_FRAME,
        pose=ts.types["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=covariance),
        twist=ts.types["geometry_msgs/msg/TwistWithCovariance"](
            twist=_twist(f.linear, f.angular, ts), covariance=covariance.copy()))


def odometry_to_state(spec: RobotSpec, msg: Any) -> np.ndarray:
    """State [nx] of a ``nav_msgs/msg/Odometry`` (REP-105: twist in ``base_link``)."""
    _check_type(msg, ODOMETRY)
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    return odom_fields_to_state(spec, [p.x, p.y, p.z], [q.x, q.y, q.z, q.w],
                                [lin.x, lin.y, lin.z], [ang.x, ang.y, ang.z])


def action_to_twist(spec: RobotSpec, action: Any, typestore: Typestore | None = None) -> Any:
    """``geometry_msgs/msg/Twist`` carrying an action [nu] (``/cmd_vel``)."""
    ts = typestore or jazzy_typestore()
    return _twist(*action_to_twist_fields(spec, action), ts)


def action_to_twist_stamped(spec: RobotSpec, action: Any, stamp_ns: int,
                            frame_id: str = BASE_FRAME,
                            typestore: Typestore | None = None) -> Any:
    """``geometry_msgs/msg/TwistStamped`` carrying an action [nu] (``/cmd``, ``/cmd_applied``),
    stamped with the state stamp it answers."""
    ts = typestore or jazzy_typestore()
    return ts.types[TWIST_STAMPED](header=header_msg(stamp_ns, frame_id, ts),
                                   twist=_twist(*action_to_twist_fields(spec, action), ts))


def twist_to_action(spec: RobotSpec, msg: Any) -> np.ndarray:
    """Action [nu] from a ``Twist`` or ``TwistStamped``."""
    twist = msg.twist if getattr(msg, "__msgtype__", None) == TWIST_STAMPED else msg
    _check_type(twist, TWIST)
    lin, ang = twist.linear, twist.angular
    return twist_fields_to_action(spec, [lin.x, lin.y, lin.z], [ang.x, ang.y, ang.z])


def _joint_state(names: list[str], positions: np.ndarray, stamp_ns: int,
                 ts: Typestore) -> Any:
    empty = np.zeros(0, dtype=np.float64)
    return ts.types[JOINT_STATE](header=header_msg(stamp_ns, "", ts), name=names,
                                 position=positions.astype(np.float64), velocity=empty,
                                 effort=empty.copy())


def env_to_joint_state(spec: RobotSpec, env: Any, stamp_ns: int,
                       typestore: Typestore | None = None) -> Any:
    """``/sim/env_factors`` JointState for env factors [ne] of the state stamped ``stamp_ns``."""
    return _joint_state(*env_to_joint_fields(spec, env), stamp_ns,
                        typestore or jazzy_typestore())


def joint_state_to_env(spec: RobotSpec, msg: Any) -> np.ndarray:
    """Env factors [ne] from a ``/sim/env_factors`` JointState (labels checked)."""
    _check_type(msg, JOINT_STATE)
    return joint_fields_to_env(spec, msg.name, msg.position)


def latent_to_joint_state(z: Any, history_complete: bool, stamp_ns: int,
                          typestore: Typestore | None = None) -> Any:
    """``/robot/latent`` JointState: z [nz] and the history-complete flag."""
    return _joint_state(*latent_to_joint_fields(z, history_complete), stamp_ns,
                        typestore or jazzy_typestore())


def joint_state_to_latent(msg: Any, nz: int | None = None) -> tuple[np.ndarray, bool]:
    """(z [nz], history_complete) from a ``/robot/latent`` JointState."""
    _check_type(msg, JOINT_STATE)
    return joint_fields_to_latent(msg.name, msg.position, nz)


#: The camera frames' frame id (the optical frame: z forward, x right, y down).
CAMERA_FRAME = "camera_optical_frame"
IMAGE, CAMERA_INFO = "sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo"


def image_to_msg(image_bgr: np.ndarray, stamp_ns: int, typestore: Typestore | None = None,
                 frame_id: str = CAMERA_FRAME) -> Any:
    """sensor_msgs/Image (bgr8) of a BGR uint8 image [H, W, 3]."""
    ts = typestore or jazzy_typestore()
    img = np.ascontiguousarray(image_bgr, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"expected a BGR image [H, W, 3], got shape {img.shape}")
    h, w = img.shape[:2]
    return ts.types[IMAGE](header=header_msg(stamp_ns, frame_id, ts), height=h, width=w,
                           encoding="bgr8", is_bigendian=0, step=w * 3, data=img.ravel())


def camera_info_to_msg(info: dict, stamp_ns: int, typestore: Typestore | None = None,
                       frame_id: str = CAMERA_FRAME) -> Any:
    """sensor_msgs/CameraInfo of a simulator's ``camera_info()`` dict (width, height, K [9],
    P [12], D, distortion_model)."""
    ts = typestore or jazzy_typestore()
    roi = ts.types["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0,
                                                        width=0, do_rectify=False)
    return ts.types[CAMERA_INFO](
        header=header_msg(stamp_ns, frame_id, ts), height=int(info["height"]),
        width=int(info["width"]), distortion_model=info.get("distortion_model", "plumb_bob"),
        d=np.asarray(info.get("D", [0.0] * 5), dtype=np.float64),
        k=np.asarray(info["K"], dtype=np.float64), r=np.eye(3).reshape(-1),
        p=np.asarray(info["P"], dtype=np.float64), binning_x=0, binning_y=0, roi=roi)
