"""Arrays <-> rclpy messages: the rclpy side of the one message layer. The mapping itself (stamps
and their range, frame names, which Twist field carries which action component, the checked
odometry fields, quaternion checks) is data/messages.py's, which the bags use too; this module
only builds and reads the rclpy objects through it. Odometry is written as the state gives it
(the receivers check: a NaN state reaches the planner, which answers with the safe command).
The layouts come from ``robots/`` (REP-105 odometry, the ``command_fields`` of each platform, the
JointState labels of docs/architecture.md)."""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import CameraInfo, Image, JointState

from adnode_ros.data.messages import (
    BASE_FRAME,
    MAX_STAMP_NS,
    ODOM_FRAME,
    TWIST_FIELDS,
    QuaternionError,
    odom_fields_to_state,
    sec_nanosec_to_stamp,
    stamp_to_sec_nanosec,
    state_to_odom_fields,
    twist_slots,
    unit_quaternion,
    valid_sec_nanosec,
)
from adnode_ros.robots import RobotSpec
from adnode_ros.stamps import NS_PER_S


def stamp_msg(stamp_ns: int) -> Time:
    """builtin_interfaces/Time of a stamp in integer nanoseconds (ValueError outside
    [0, MAX_STAMP_NS])."""
    sec, nanosec = stamp_to_sec_nanosec(stamp_ns)
    return Time(sec=sec, nanosec=nanosec)


def valid_stamp(stamp: Time) -> bool:
    """Whether a received stamp is a time that can be stamped back onto messages; a node drops
    (and counts) a message that is not."""
    return valid_sec_nanosec(stamp.sec, stamp.nanosec)


def stamp_ns(stamp: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return sec_nanosec_to_stamp(stamp.sec, stamp.nanosec)


def odometry(spec: RobotSpec, state: np.ndarray, stamp: int) -> Odometry:
    """nav_msgs/Odometry of a state [nx] (frame ``odom``, child ``base_link``), its fields
    unchecked (data/messages.state_to_odom_fields says why)."""
    f = state_to_odom_fields(spec, state, checked=False)
    pos, quat, lin, ang = f.position, f.orientation, f.linear, f.angular
    msg = Odometry()
    msg.header.stamp = stamp_msg(stamp)
    msg.header.frame_id = ODOM_FRAME
    msg.child_frame_id = BASE_FRAME
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = (float(v) for v in pos)
    o.x, o.y, o.z, o.w = (float(v) for v in quat)
    t = msg.twist.twist
    t.linear.x, t.linear.y, t.linear.z = (float(v) for v in lin)
    t.angular.x, t.angular.y, t.angular.z = (float(v) for v in ang)
    return msg


#: Why an odometry message was rejected, as counted in /diagnostics.
REJECTED_QUATERNION = "rejected_odom_quaternion"
REJECTED_NON_FINITE = "rejected_odom_non_finite"


def _odom_fields(msg: Odometry) -> tuple[np.ndarray, ...]:
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    t = msg.twist.twist
    return (np.array([p.x, p.y, p.z]), np.array([o.x, o.y, o.z, o.w]),
            np.array([t.linear.x, t.linear.y, t.linear.z]),
            np.array([t.angular.x, t.angular.y, t.angular.z]))


def state_from_odometry(spec: RobotSpec, msg: Odometry) -> np.ndarray:
    """The state [nx] an Odometry message carries, unchecked (NaN/Inf pass through; for nodes
    that only observe). Nodes that act on it use :func:`checked_state_from_odometry`."""
    return odom_fields_to_state(spec, *_odom_fields(msg), checked=False)


def checked_state_from_odometry(spec: RobotSpec, msg: Odometry) -> np.ndarray:
    """The state [nx] of an Odometry message through the one field mapping of
    data/messages.py: ValueError on NaN/Inf, QuaternionError (a ValueError) on an orientation
    that is not a unit quaternion (norm outside 1 ± 1e-3)."""
    return odom_fields_to_state(spec, *_odom_fields(msg))


def rejection_reason(err: ValueError) -> str:
    """The /diagnostics counter of an odometry message :func:`checked_state_from_odometry`
    refused with ``err``."""
    return REJECTED_QUATERNION if isinstance(err, QuaternionError) else REJECTED_NON_FINITE


def check_pose_quaternion(o) -> np.ndarray:
    """The xyzw [4] of a geometry_msgs/Quaternion, QuaternionError unless a unit one."""
    return unit_quaternion("pose orientation (x, y, z, w)", [o.x, o.y, o.z, o.w])


def _twist_values(twist: Twist) -> np.ndarray:
    """The six Twist components in data/messages.py's ``TWIST_FIELDS`` order."""
    lin, ang = twist.linear, twist.angular
    return np.array([lin.x, lin.y, lin.z, ang.x, ang.y, ang.z], dtype=float)


def action_from_twist(spec: RobotSpec, twist: Twist) -> np.ndarray:
    """The action [nu] a Twist carries in the platform's ``command_fields`` (the mapping of
    data/messages.twist_slots; values as received: the receivers check them)."""
    return _twist_values(twist)[twist_slots(spec)]


def twist_from_action(spec: RobotSpec, action: np.ndarray) -> Twist:
    """A Twist with ``action`` [nu] in the platform's ``command_fields`` (others zero)."""
    a = np.atleast_1d(np.asarray(action, dtype=float))[:spec.nu]
    values = np.zeros(len(TWIST_FIELDS))
    values[twist_slots(spec)[:len(a)]] = a
    twist = Twist()
    lin, ang = twist.linear, twist.angular
    lin.x, lin.y, lin.z, ang.x, ang.y, ang.z = (float(v) for v in values)
    return twist


def twist_stamped(spec: RobotSpec, action: np.ndarray, stamp: int) -> TwistStamped:
    """geometry_msgs/TwistStamped of an action [nu] stamped ``stamp`` ns."""
    msg = TwistStamped()
    msg.header.stamp = stamp_msg(stamp)
    msg.header.frame_id = BASE_FRAME
    msg.twist = twist_from_action(spec, action)
    return msg


def joint_state(labels: tuple[str, ...], values: np.ndarray, stamp: int) -> JointState:
    """sensor_msgs/JointState used as a stamped labelled vector (docs/architecture.md)."""
    msg = JointState()
    msg.header.stamp = stamp_msg(stamp)
    msg.name = list(labels)
    msg.position = [float(v) for v in values]
    return msg


def image_bgr8(img: np.ndarray, stamp: int, frame_id: str = "camera_optical_frame") -> Image:
    """sensor_msgs/Image (bgr8) of an image [H, W, 3] uint8."""
    msg = Image()
    msg.header.stamp = stamp_msg(stamp)
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(img.shape[0]), int(img.shape[1])
    msg.encoding = "bgr8"
    msg.is_bigendian = 0
    msg.step = int(img.shape[1] * 3)
    msg.data = np.ascontiguousarray(img, dtype=np.uint8).tobytes()
    return msg


def bgr_from_image(msg: Image) -> np.ndarray:
    """The [H, W, 3] uint8 array of a bgr8 Image; ValueError for other encodings/sizes."""
    if msg.encoding != "bgr8":
        raise ValueError(f"expected a bgr8 image, got encoding {msg.encoding!r}")
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if msg.height == 0 or msg.width == 0 or data.size != msg.height * msg.step \
            or msg.step < msg.width * 3:
        raise ValueError(f"image {msg.width}x{msg.height} step {msg.step} does not match its "
                         f"{data.size} data bytes")
    return data.reshape(msg.height, msg.step)[:, :msg.width * 3].reshape(
        msg.height, msg.width, 3)


def camera_info(info: dict, stamp: int, frame_id: str = "camera_optical_frame") -> CameraInfo:
    """sensor_msgs/CameraInfo from the simulator's ``camera_info()`` dict (width, height,
    K, D, P as row-major lists)."""
    msg = CameraInfo()
    msg.header.stamp = stamp_msg(stamp)
    msg.header.frame_id = frame_id
    msg.width, msg.height = int(info["width"]), int(info["height"])
    msg.distortion_model = "plumb_bob"
    msg.d = [float(v) for v in info.get("D", [0.0] * 5)]
    msg.k = [float(v) for v in np.ravel(info["K"])]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [float(v) for v in np.ravel(info["P"])]
    return msg


def planned_path(spec: RobotSpec, trajectory: np.ndarray, stamp: int, frame_id: str) -> Path:
    """nav_msgs/Path of predicted states [H+1, nx] (positions and orientations), the k-th
    pose stamped ``stamp`` + k·dt."""
    msg = Path()
    msg.header.stamp = stamp_msg(stamp)
    msg.header.frame_id = frame_id
    step_ns = round(spec.dt * NS_PER_S)
    for k, state in enumerate(trajectory):
        f = state_to_odom_fields(spec, state, checked=False)
        pos, quat = f.position, f.orientation
        ps = PoseStamped()
        ps.header.stamp = stamp_msg(min(stamp + k * step_ns, MAX_STAMP_NS))
        ps.header.frame_id = frame_id
        p, o = ps.pose.position, ps.pose.orientation
        p.x, p.y, p.z = (float(v) for v in pos)
        o.x, o.y, o.z, o.w = (float(v) for v in quat)
        msg.poses.append(ps)
    return msg

