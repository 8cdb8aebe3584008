"""The camera pipeline without ROS: rendered frames -> blob tracker -> state estimator.

What ``camera_blob_tracker`` and ``state_estimator`` do in the graph, in one object, so a
collection run can record ``/robot/odom`` as the graph would (the same tracker and estimator
classes, default settings = the simulated camera's). A frame whose patches are not found gives
no pose (counted in ``lost_frames``), exactly as the tracker node publishes nothing for it.
"""

from __future__ import annotations

import numpy as np

from adnode_ros.perception.blob_tracker import BlobTracker, BlobTrackerSettings
from adnode_ros.perception.camera import CameraIntrinsics
from adnode_ros.perception.state_estimator import StateEstimator, StateEstimatorSettings


class CameraPipeline:
    """Frames (stamp ns, BGR uint8 [H, W, 3]) in, estimated states [x, y, θ, ẋ, ẏ, ω] out.

    Args:
        camera_info: the camera's CameraInfo fields (``DiffDriveSim.camera_info()``).
        tracker / estimator: their settings; default the simulated diff-drive's.
    """

    def __init__(self, camera_info: dict, tracker: BlobTrackerSettings | None = None,
                 estimator: StateEstimatorSettings | None = None) -> None:
        self.intrinsics = CameraIntrinsics.from_mapping(camera_info)
        self.tracker = BlobTracker(tracker)
        self.estimator = StateEstimator(estimator)
        self.lost_frames = 0

    def frame(self, stamp_ns: int, image_bgr: np.ndarray) -> np.ndarray | None:
        """Feed one frame; returns the state estimated at ``stamp_ns`` when the estimator
        publishes one for it (every round(dt·fps)-th frame), else None."""
        result = self.tracker.track(image_bgr, self.intrinsics)
        if not result.ok:
            self.lost_frames += 1
            return None
        pose = result.pose
        estimate, _ = self.estimator.add_pose(stamp_ns, pose.x, pose.y, pose.theta)
        return None if estimate is None else estimate.state
