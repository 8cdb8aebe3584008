"""The planner's rollout markers (visualization_msgs/MarkerArray) written straight to CDR.

Built as rclpy objects, 32 rollouts of 21 points are 672 Point messages: 4.7 ms to build and
4 ms to serialize on this project's 2-core AMD EPYC, in the planner's thread, between two steps.
Written here with numpy (the points of one rollout are one array copy) it is a fraction of a
millisecond, and the planner publishes the bytes (rclpy ``Publisher.publish(bytes)``). They
decode (rclpy, rosbags) to the message rclpy would serialise, to the same length (test; rclpy
leaves its padding bytes unset, here they are zero): plain little-endian CDR (XCDR1) as ROS 2
uses, the 4-byte encapsulation header, then every
primitive aligned to its size from the start of the data, strings as a length (with the NUL)
and the bytes, sequences as a count and the elements.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

import numpy as np

from adnode_ros.data.messages import rollout_colours, stamp_to_sec_nanosec, state_positions
from adnode_ros.robots import RobotSpec

#: CDR little-endian encapsulation (the 4 bytes before the data).
CDR_LE = b"\x00\x01\x00\x00"
#: visualization_msgs/Marker: ``type`` LINE_STRIP, ``action`` ADD and DELETEALL.
LINE_STRIP, ADD, DELETEALL = 4, 0, 3


class CdrWriter:
    """Appends CDR primitives, aligned as CDR aligns them."""

    def __init__(self) -> None:
        self.buf = bytearray(CDR_LE)

    def align(self, size: int) -> None:
        self.buf += b"\x00" * (-(len(self.buf) - len(CDR_LE)) % size)

    def pack(self, fmt: str, *values) -> None:
        """Values of one primitive type (``fmt`` a struct code repeated, e.g. ``"<3d"``)."""
        self.align(struct.calcsize("<" + fmt[-1]))
        self.buf += struct.pack(fmt, *values)

    def string(self, text: str) -> None:
        data = text.encode("utf-8") + b"\x00"
        self.pack("<I", len(data))
        self.buf += data

    def boolean(self, value: bool) -> None:
        self.buf += b"\x01" if value else b"\x00"

    def header(self, stamp_ns: int, frame_id: str) -> None:
        sec, nanosec = stamp_to_sec_nanosec(stamp_ns)
        self.pack("<iI", sec, nanosec)
        self.string(frame_id)

    def points(self, xyz: np.ndarray) -> None:
        """A geometry_msgs/Point[] of positions [K, 3] (m)."""
        self.pack("<I", len(xyz))
        if len(xyz):
            self.align(8)
            self.buf += np.ascontiguousarray(xyz, dtype="<f8").tobytes()

    def bytes(self) -> bytes:
        return bytes(self.buf)


def _marker(w: CdrWriter, stamp_ns: int, frame_id: str, ns: str, marker_id: int, action: int,
            width: float, rgba: Sequence[float], points: np.ndarray) -> None:
    w.header(stamp_ns, frame_id)
    w.string(ns)
    w.pack("<iii", marker_id, LINE_STRIP if action == ADD else 0, action)
    w.pack("<7d", 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)            # pose: origin, identity
    w.pack("<3d", width if action == ADD else 0.0, 0.0, 0.0)    # scale
    w.pack("<4f", *rgba)                                         # color
    w.pack("<iI", 0, 0)                                          # lifetime: forever
    w.boolean(False)                                             # frame_locked
    w.points(points)
    w.pack("<I", 0)                                              # colors[]
    w.string("")                                                 # texture_resource
    w.header(0, "")                                              # texture: header,
    w.string("")                                                 # format,
    w.pack("<I", 0)                                              # data[]
    w.pack("<I", 0)                                              # uv_coordinates[]
    w.string("")                                                 # text
    w.string("")                                                 # mesh_resource
    w.string("")                                                 # mesh_file: filename,
    w.pack("<I", 0)                                              # data[]
    w.boolean(False)                                             # mesh_use_embedded_materials


def marker_array_cdr(stamp_ns: int, frame_id: str,
                     lines: Sequence[tuple[str, int, float, Sequence[float], np.ndarray]]
                     ) -> bytes:
    """A MarkerArray of a DELETEALL and LINE_STRIP markers, each ``(ns, id, width m, rgba,
    points [K, 3])``, all stamped ``stamp_ns`` in ``frame_id``, as CDR bytes."""
    w = CdrWriter()
    w.pack("<I", 1 + len(lines))
    _marker(w, stamp_ns, frame_id, "", 0, DELETEALL, 0.0, (0.0, 0.0, 0.0, 0.0),
            np.zeros((0, 3)))
    for ns, marker_id, width, rgba, points in lines:
        _marker(w, stamp_ns, frame_id, ns, marker_id, ADD, width, rgba, points)
    return w.bytes()


#: Marker namespaces of /mppi/rollouts: the sampled rollouts and the optimal one.
ROLLOUTS_NS, OPTIMAL_NS = "mppi_rollouts", "mppi_optimal"
#: Line widths (m) and alpha of the rollout and optimal-trajectory markers; the optimal's RGB.
ROLLOUT_WIDTH_M, OPTIMAL_WIDTH_M = 0.004, 0.012
ROLLOUT_ALPHA, OPTIMAL_RGBA = 0.6, (0.1, 0.4, 1.0, 1.0)


def rollout_markers_cdr(spec: RobotSpec, rollouts: np.ndarray, costs: np.ndarray,
                        trajectory: np.ndarray | None, stamp_ns: int, frame_id: str) -> bytes:
    """/mppi/rollouts of one MPPI step (as nav2's MPPI controller shows its trajectories): a
    DELETEALL, one LINE_STRIP per sampled rollout [K, H+1, nx] (namespace ``mppi_rollouts``,
    id k, coloured by cost: data/messages.rollout_colours) and the optimal trajectory
    [H+1, nx] (``mppi_optimal``, id 0), as MarkerArray CDR."""
    points = state_positions(spec, rollouts)
    lines = [(ROLLOUTS_NS, k, ROLLOUT_WIDTH_M, (*rgb, ROLLOUT_ALPHA), line)
             for k, (line, rgb) in enumerate(zip(points, rollout_colours(costs), strict=True))]
    if trajectory is not None:
        lines.append((OPTIMAL_NS, 0, OPTIMAL_WIDTH_M, OPTIMAL_RGBA,
                      state_positions(spec, trajectory)))
    return marker_array_cdr(stamp_ns, frame_id, lines)
