"""The live view: the running graph over the Foxglove WebSocket protocol (foxglove-sdk).

Every topic of :data:`FORWARDED` goes out as it came, CDR with its ``ros2msg`` schema (the
rosbags Jazzy typestore's definitions, which the bags carry too), so Foxglove decodes it as it
decodes a recorded bag and one layout serves both. Derived from them:

* ``/view/trail`` (nav_msgs/Path): the last ``trail_length`` odometry poses (3-D for the
  quadrotor), every ``trail_every`` odometry messages;
* ``/view/camera`` (sensor_msgs/CompressedImage, JPEG): every ``image_every``-th camera frame
  with the tracker's two patches and the estimated pose drawn on it (viewer/overlay.py);
* ``/view/planner`` (JSON): per planned step the planner's source (plan / warmup / explore /
  safe), compute time and effective sample size, from its /diagnostics;
* ``/view/latent`` (JSON): z̃, whether its history is complete, the training factors it
  decodes to (with ``model_path``: :meth:`DynamicsModel.nearest_factors`) and the true ones
  (/sim/env_factors, in simulation).

Nothing here touches ROS: the node (nodes/live_view.py) hands in each message's topic, type and
CDR bytes. The view only listens: it publishes nothing into the graph.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path
from typing import Any

import foxglove
import numpy as np

from adnode_ros.data.messages import (
    ODOM_FRAME,
    header_msg,
    header_stamp_ns,
    jazzy_typestore,
    joint_state_to_latent,
)
from adnode_ros.perception.blob_tracker import BlobTracker, BlobTrackerSettings, decode_image
from adnode_ros.perception.camera import CalibrationError, CameraIntrinsics
from adnode_ros.robots import get_robot
from adnode_ros.robots.frames import quat_xyzw_to_yaw
from adnode_ros.settings import from_ros_params_file, package_config_dir
from adnode_ros.viewer.overlay import Overlay, jpeg
from adnode_ros.viewer.settings import LiveViewSettings

#: The graph's topics the view forwards as they are, with their types.
FORWARDED = {
    "/robot/pose": "geometry_msgs/msg/PoseStamped",
    "/robot/odom": "nav_msgs/msg/Odometry",
    "/sim/ground_truth": "nav_msgs/msg/Odometry",
    "/goal_pose": "geometry_msgs/msg/PoseStamped",
    "/plan": "nav_msgs/msg/Path",
    "/robot/planned_path": "nav_msgs/msg/Path",
    "/mppi/rollouts": "visualization_msgs/msg/MarkerArray",
    "/sim/env_factors": "sensor_msgs/msg/JointState",   # before /robot/latent: see SUBSCRIBED
    "/robot/latent": "sensor_msgs/msg/JointState",
    "/cmd_applied": "geometry_msgs/msg/TwistStamped",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/camera/camera_info": "sensor_msgs/msg/CameraInfo",
}
#: Read but not forwarded (a raw frame is ~1 MB: /view/camera carries it, annotated, as JPEG).
IMAGE_TOPIC, IMAGE_TYPE = "/camera/image_raw", "sensor_msgs/msg/Image"
#: Every topic the view subscribes to, in the order the node subscribes. rclpy's executor
#: takes the ready subscriptions of a node in that order, so the newest /sim/env_factors is
#: taken before the /robot/latent of the same view tick and /view/latent's ``true`` is that
#: step's (empty until the first /sim/env_factors arrived).
SUBSCRIBED = {**FORWARDED, IMAGE_TOPIC: IMAGE_TYPE}
TRAIL, CAMERA, PLANNER, LATENT = "/view/trail", "/view/camera", "/view/planner", "/view/latent"
PATH_TYPE, JPEG_TYPE = "nav_msgs/msg/Path", "sensor_msgs/msg/CompressedImage"
PLANNER_STATUS = "mppi_planner"


class LiveView:
    """Forwards and derives (module docstring); :meth:`serve` starts the WebSocket server.

    Args:
        settings: the view's settings.
        context: the foxglove context the channels log to (default a new one; the server
            :meth:`serve` starts is its only sink).
    """

    def __init__(self, settings: LiveViewSettings, context: foxglove.Context | None = None
                 ) -> None:
        self.settings = settings
        self.spec = get_robot(settings.robot)
        self.context = context or foxglove.Context()
        self.ts = jazzy_typestore()
        self.channels: dict[str, foxglove.Channel] = {}
        self.trail: deque[tuple[int, Any]] = deque(maxlen=settings.trail_length)
        self.counts = {"odometry": 0, "frames": 0, "annotated": 0}
        self.estimate: tuple[float, float, float] | None = None
        self.factors: dict[str, float] = {}
        self.intrinsics: CameraIntrinsics | None = None
        tracker_file = settings.tracker_params_file or tracker_file_default()
        self.tracker_settings = from_ros_params_file(BlobTrackerSettings, tracker_file,
                                                     "camera_blob_tracker")
        self.tracker = BlobTracker(self.tracker_settings)
        self.model = None
        if settings.model_path:
            from adnode_ros.dynamics import load_model  # torch only when decoding

            self.model = load_model(settings.model_path, robot=settings.robot)
        for topic, msgtype in {**FORWARDED, TRAIL: PATH_TYPE, CAMERA: JPEG_TYPE,
                               PLANNER: None, LATENT: None}.items():
            self._channel(topic, msgtype)   # advertised from the start, data or not

    def serve(self) -> Any:
        """The Foxglove WebSocket server on the settings' host and port (its ``port`` is the
        one bound, e.g. for port 0)."""
        return foxglove.start_server(name="adnode_ros live view", host=self.settings.host,
                                     port=self.settings.port, context=self.context)

    # -- channels -------------------------------------------------------------------------
    def _channel(self, topic: str, msgtype: str | None) -> foxglove.Channel:
        """The topic's channel (made once): CDR with its ros2msg schema, or JSON."""
        channel = self.channels.get(topic)
        if channel is None:
            if msgtype is None:
                channel = foxglove.Channel(topic, context=self.context)
            else:
                text, _ = self.ts.generate_msgdef(msgtype, ros_version=2)
                schema = foxglove.Schema(name=msgtype, encoding="ros2msg",
                                         data=text.encode("utf-8"))
                channel = foxglove.Channel(topic, schema=schema, message_encoding="cdr",
                                           context=self.context)
            self.channels[topic] = channel
        return channel

    def _send(self, topic: str, msgtype: str, msg: Any) -> None:
        self._channel(topic, msgtype).log(bytes(self.ts.serialize_cdr(msg, msgtype)))

    # -- input ----------------------------------------------------------------------------
    def on_message(self, topic: str, cdr: bytes) -> None:
        """One message of a :data:`SUBSCRIBED` topic, as CDR bytes."""
        msgtype = SUBSCRIBED[topic]
        if topic in FORWARDED:
            self._channel(topic, msgtype).log(bytes(cdr))
        handler = self._HANDLERS.get(topic)
        if handler is not None:
            handler(self, self.ts.deserialize_cdr(cdr, msgtype))

    def _on_odometry(self, msg: Any) -> None:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        self.estimate = (p.x, p.y, quat_xyzw_to_yaw(np.array([q.x, q.y, q.z, q.w])))
        self.trail.append((header_stamp_ns(msg), msg.pose.pose))
        self.counts["odometry"] += 1
        if self.counts["odometry"] % self.settings.trail_every == 0:
            self._send(TRAIL, PATH_TYPE, self.trail_path())

    def trail_path(self) -> Any:
        """nav_msgs/Path of the kept odometry poses, stamped with the newest."""
        types, ts = self.ts.types, self.ts
        poses = [types["geometry_msgs/msg/PoseStamped"](
            header=header_msg(stamp, ODOM_FRAME, ts), pose=pose) for stamp, pose in self.trail]
        return types[PATH_TYPE](header=header_msg(self.trail[-1][0], ODOM_FRAME, ts),
                                poses=poses)

    def _on_camera_info(self, msg: Any) -> None:
        try:
            self.intrinsics = CameraIntrinsics(
                width=msg.width, height=msg.height, k=tuple(msg.k), d=tuple(msg.d),
                distortion_model=msg.distortion_model, p=tuple(msg.p), r=tuple(msg.r))
        except CalibrationError:
            self.intrinsics = None

    def _on_image(self, msg: Any) -> None:
        self.counts["frames"] += 1
        if (self.counts["frames"] - 1) % self.settings.image_every or self.intrinsics is None:
            return
        image = decode_image(msg.data, msg.width, msg.height, msg.step, msg.encoding)
        if not isinstance(image, np.ndarray):   # a frame the tracker cannot read either
            return
        patches = self.tracker.track(image, self.intrinsics).pose
        drawn = Overlay(self.tracker_settings, self.intrinsics).draw(image, patches,
                                                                     self.estimate)
        out = self.ts.types[JPEG_TYPE](header=msg.header, format="jpeg", data=np.frombuffer(
            jpeg(drawn, self.settings.jpeg_quality), dtype=np.uint8))
        self._send(CAMERA, JPEG_TYPE, out)
        self.counts["annotated"] += 1

    def _on_diagnostics(self, msg: Any) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name != PLANNER_STATUS or "stamp_ns" not in values:
                continue
            self._channel(PLANNER, None).log(planner_values(values))

    def _on_env(self, msg: Any) -> None:
        self.factors = {name: float(v) for name, v in zip(msg.name, msg.position, strict=False)}

    def _on_latent(self, msg: Any) -> None:
        z, complete = joint_state_to_latent(msg)
        out: dict[str, Any] = {"stamp_ns": header_stamp_ns(msg), "z": z.tolist(),
                               "history_complete": complete, "true": self.factors}
        if self.model is not None and complete:
            out["decoded"] = self.decoded(z)
        self._channel(LATENT, None).log(out)

    def decoded(self, z: np.ndarray) -> dict[str, float]:
        """{factor label: value} of the training factors z decodes to (empty without)."""
        import torch

        with torch.no_grad():
            e = self.model.nearest_factors(torch.as_tensor(z, dtype=torch.float32)[None])
        if e is None:
            return {}
        return dict(zip(self.spec.env_factor_labels, e[0].tolist(), strict=True))

    _HANDLERS = {"/robot/odom": _on_odometry, "/camera/camera_info": _on_camera_info,
                 IMAGE_TOPIC: _on_image, "/diagnostics": _on_diagnostics,
                 "/sim/env_factors": _on_env, "/robot/latent": _on_latent}


def planner_values(values: dict[str, str]) -> dict[str, Any]:
    """/view/planner's message from the planner's per-step diagnostics values: the stamp, the
    source and, where given, the compute and odometry-to-command times (ms) and the effective
    sample size, as numbers."""
    out: dict[str, Any] = {"stamp_ns": int(values["stamp_ns"]), "source": values.get("source")}
    for key in ("compute_ms", "odom_to_cmd_ms", "effective_samples"):
        if key in values:
            try:
                out[key] = float(values[key])
            except ValueError:
                continue
    return out


def tracker_file_default() -> Path:
    """The package's camera_blob_tracker params file (the view's default tracker settings)."""
    return package_config_dir() / "camera_blob_tracker.yaml"
