"""One writer for a collected step's messages, as the live graph publishes them: the bridge's
ground truth and env factors, the camera pipeline's odometry, the driver's command and the
bridge's applied (clipped) command. Both collections (simulated.py, sphero.py) write through
it, so their bags carry the graph's topics and types."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from adnode_ros.data.bag_io import BagWriter
from adnode_ros.data.messages import (
    CMD_APPLIED_TOPIC,
    ENV_TOPIC,
    GROUND_TRUTH_TOPIC,
    JOINT_STATE,
    ODOM_TOPIC,
    ODOMETRY,
    TWIST,
    TWIST_STAMPED,
    action_to_twist,
    action_to_twist_stamped,
    command_msgtype,
    env_to_joint_state,
    state_to_odometry,
)
from adnode_ros.robots import RobotSpec

#: Topic keys of :class:`StepWriter` (``topics``) -> the bag topic.
TOPICS = {"truth": GROUND_TRUTH_TOPIC, "env": ENV_TOPIC, "odom": ODOM_TOPIC,
          "applied": CMD_APPLIED_TOPIC}


class StepWriter:
    """Writes one robot's step messages to ``bag``; ``topics`` (keys of :data:`TOPICS` and
    ``command``) are added as connections in that order."""

    def __init__(self, bag: BagWriter, spec: RobotSpec, topics: Sequence[str]) -> None:
        self.bag, self.spec = bag, spec
        self.command_type = command_msgtype(spec)
        types = {"truth": ODOMETRY, "env": JOINT_STATE, "odom": ODOMETRY,
                 "applied": TWIST_STAMPED, "command": self.command_type}
        for key in topics:
            bag.add_connection(TOPICS.get(key, spec.command_topic), types[key])

    def truth(self, stamp_ns: int, state: np.ndarray) -> None:
        self.bag.write(GROUND_TRUTH_TOPIC, stamp_ns, state_to_odometry(self.spec, state, stamp_ns))

    def env(self, stamp_ns: int, factors: np.ndarray) -> None:
        self.bag.write(ENV_TOPIC, stamp_ns, env_to_joint_state(self.spec, factors, stamp_ns))

    def odometry(self, stamp_ns: int, state: np.ndarray, spec: RobotSpec | None = None) -> None:
        """The camera pipeline's estimate (``spec``: its layout, default the robot's)."""
        self.bag.write(ODOM_TOPIC, stamp_ns, state_to_odometry(spec or self.spec, state,
                                                               stamp_ns))

    def command(self, stamp_ns: int, command: np.ndarray) -> np.ndarray:
        """The driver's ``command`` and the applied one (clipped to the bounds, stamped with
        the state it is applied at); returns the applied action."""
        msg = action_to_twist(self.spec, command) if self.command_type == TWIST \
            else action_to_twist_stamped(self.spec, command, stamp_ns)
        self.bag.write(self.spec.command_topic, stamp_ns, msg)
        applied = self.spec.clip_action(command)
        self.bag.write(CMD_APPLIED_TOPIC, stamp_ns,
                       action_to_twist_stamped(self.spec, applied, stamp_ns))
        return applied
