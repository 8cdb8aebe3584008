"""QoS between rclpy and the bag: what bag_recorder subscribes with and what it stores as a
connection's offered QoS (rosbag2's ``offered_qos_profiles``)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from adnode_ros.stamps import NS_PER_S


def _qos_time(duration) -> QosTime:
    ns = duration.nanoseconds
    return QosTime(sec=ns // NS_PER_S, nsec=ns % NS_PER_S)


def offered_qos(profile: QoSProfile) -> Qos:
    """A QoS profile as the bag stores it (rosbags' Qos; same enum values)."""
    return Qos(history=QosHistory(int(profile.history)), depth=profile.depth,
               reliability=QosReliability(int(profile.reliability)),
               durability=QosDurability(int(profile.durability)),
               deadline=_qos_time(profile.deadline), lifespan=_qos_time(profile.lifespan),
               liveliness=QosLiveliness(int(profile.liveliness)),
               liveliness_lease_duration=_qos_time(profile.liveliness_lease_duration),
               avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


def subscription_qos(depth: int) -> QoSProfile:
    """The recorder's subscription QoS: reliable, volatile, keep-last ``depth`` (it matches
    every reliable publisher; the project's publishers all are)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
