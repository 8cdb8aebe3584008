"""Reference paths and trajectories (docs/architecture.md, "Task geometry"), ROS-free, numpy
float64.

* :class:`PolylinePath`: a planar path as a polyline with arc length; batched closest-point
  query (exact projection onto the segments), point and heading at an arc length.
* :func:`stadium_path`: the diff-drive stadium, two 1.0 m straights along x at y = ±0.4 m joined
  by semicircles of radius 0.4 m, centred on the origin, driven counter-clockwise from
  (0, −0.4 m) heading +x; length L = 2 + 0.8π ≈ 4.513 m.
* :func:`waypoint_path`: a user's list of waypoints.
* :func:`circle_path`: a circle of radius r about a centre, driven counter-clockwise from its
  top (centre + (0, r)) heading −x (the Sphero's Table 4 path).
* :class:`LapProgress`: arc length advanced along a path since the start, searched near the last
  projection (self-crossing paths) with wrap-around on closed paths.
* :class:`CircleReference` / :class:`HoverReference`: the quadrotor's time-indexed position
  reference, p_ref(t) = c + 0.5 m·(cos 2πt/5 s, sin 2πt/5 s, 0), or a fixed goal.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

STADIUM_STRAIGHT = 1.0  # m, length of each straight
STADIUM_RADIUS = 0.4  # m, radius of the semicircles (half the distance between the straights)
STADIUM_SPACING = 0.005  # m, arc length between polyline vertices (chord error < 10 µm)
CIRCLE_RADIUS = 0.5  # m
#: The Sphero's Table 4 circle: radius (m) about the table centre (ours; the paper gives none:
#: it fits the 1.27 m wide pool table with 0.235 m to spare and crosses the layouts' patches).
SPHERO_CIRCLE_RADIUS = 0.4
CIRCLE_PERIOD = 5.0  # s, one lap


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles (rad) wrapped to [−π, π)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


class PolylinePath:
    """A path through ``points`` [P, 2] (m), straight between vertices.

    ``closed`` joins the last vertex back to the first. Arc length s (m) starts at the first
    vertex; on a closed path every s is taken modulo the length, on an open one it is clamped
    to [0, length].
    """

    def __init__(self, points: np.ndarray | Sequence[Sequence[float]], closed: bool) -> None:
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2 or not np.all(np.isfinite(pts)):
            raise ValueError(f"a path needs at least 2 finite points [P, 2], got shape "
                             f"{pts.shape}")
        verts = np.vstack([pts, pts[:1]]) if closed else pts
        seg = np.diff(verts, axis=0)
        seg_len = np.linalg.norm(seg, axis=1)
        if np.any(seg_len <= 0.0):
            raise ValueError("a path must not repeat a point (zero-length segment)")
        self.points = pts
        self.closed = closed
        self._starts = verts[:-1]
        self._segments = seg
        self._seg_len = seg_len
        self._seg_heading = np.arctan2(seg[:, 1], seg[:, 0])
        #: arc length at each segment start [S] and at the path end (the last value).
        self.arc_length = np.concatenate([[0.0], np.cumsum(seg_len)])
        self.length = float(self.arc_length[-1])

    def _normalise(self, s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        return np.mod(s, self.length) if self.closed else np.clip(s, 0.0, self.length)

    def _locate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Segment index and fraction along it for arc lengths ``s`` [...]."""
        s = self._normalise(s)
        idx = np.clip(np.searchsorted(self.arc_length, s, side="right") - 1, 0,
                      len(self._seg_len) - 1)
        return idx, (s - self.arc_length[idx]) / self._seg_len[idx]

    def _project(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Projection of points ``flat`` [B, 2] onto every segment: (fraction along it
        [B, S] in [0, 1], squared distance [B, S] (m²))."""
        rel = flat[:, None, :] - self._starts[None]  # [B, S, 2]
        t = np.clip(np.einsum("bsi,si->bs", rel, self._segments) / self._seg_len ** 2, 0.0, 1.0)
        diff = rel - t[..., None] * self._segments[None]
        return t, np.einsum("bsi,bsi->bs", diff, diff)

    def _arc(self, best: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Arc length (m) of the points at fraction ``t`` [B] along segments ``best`` [B]."""
        s = self.arc_length[best] + t * self._seg_len[best]
        return np.mod(s, self.length) if self.closed else s

    def closest(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Closest path point to each of ``xy`` [..., 2]: (arc length [...] (m), distance
        [...] (m)); ties go to the smaller arc length."""
        q = np.asarray(xy, dtype=float)
        flat = q.reshape(-1, 2)
        t, dist2 = self._project(flat)
        best = np.argmin(dist2, axis=1)
        rows = np.arange(len(flat))
        s = self._arc(best, t[rows, best])
        return s.reshape(q.shape[:-1]), np.sqrt(dist2[rows, best]).reshape(q.shape[:-1])

    def segments_near(self, s_near: float, window_m: float) -> np.ndarray:
        """Mask [S] of the segments with a point within ``window_m`` (m) of arc length of
        ``s_near`` (m), along the path (around the joint on a closed path)."""
        start, end = self.arc_length[:-1], self.arc_length[1:]
        if not self.closed:
            s = float(np.clip(s_near, 0.0, self.length))
            return (start <= s + window_m) & (end >= s - window_m)
        if 2.0 * window_m >= self.length:
            return np.ones(len(start), dtype=bool)
        offset = np.mod(start - float(s_near), self.length)   # segment start ahead of s_near
        return (offset <= window_m) | (offset + self._seg_len >= self.length - window_m)

    def closest_near(self, xy: np.ndarray, s_near: float, window_m: float
                     ) -> tuple[float, float, float, float]:
        """Closest point to ``xy`` [2] among the path points within ``window_m`` (m) of arc
        length of ``s_near`` (m), and on the whole path: (arc length (m), distance (m)) of the
        one, then of the other (ties: smaller arc length). Both are :meth:`closest`'s numbers
        where its point lies in the window."""
        flat = np.asarray(xy, dtype=float).reshape(1, 2)
        t, dist2 = self._project(flat)
        near = self.segments_near(s_near, window_m)
        local = int(np.argmin(np.where(near, dist2[0], np.inf)))
        best = int(np.argmin(dist2[0]))
        s = self._arc(np.array([local, best]), t[0, [local, best]])
        return (float(s[0]), float(np.sqrt(dist2[0, local])), float(s[1]),
                float(np.sqrt(dist2[0, best])))

    def point_at(self, s: np.ndarray) -> np.ndarray:
        """Path points [..., 2] (m) at arc lengths ``s`` [...] (m)."""
        idx, frac = self._locate(s)
        return self._starts[idx] + frac[..., None] * self._segments[idx]

    def heading_at(self, s: np.ndarray) -> np.ndarray:
        """Path tangent direction [...] (rad, in (−π, π]) at arc lengths ``s`` [...] (m)."""
        idx, _ = self._locate(s)
        return self._seg_heading[idx]


def stadium_point(s: np.ndarray, straight: float = STADIUM_STRAIGHT,
                  radius: float = STADIUM_RADIUS) -> np.ndarray:
    """Exact stadium points [..., 2] at arc lengths ``s`` [...] from (0, −radius), CCW."""
    half = straight / 2.0
    arc = np.pi * radius
    length = 2.0 * straight + 2.0 * arc
    u = np.mod(np.asarray(s, dtype=float) + half, length)  # from the bottom-left corner
    out = np.empty(u.shape + (2,))
    # bottom straight, heading +x
    m = u < straight
    out[m] = np.stack([-half + u[m], np.full(m.sum(), -radius)], axis=-1)
    # right semicircle about (half, 0), angle −π/2 → π/2
    m = (u >= straight) & (u < straight + arc)
    a = -np.pi / 2.0 + (u[m] - straight) / radius
    out[m] = np.stack([half + radius * np.cos(a), radius * np.sin(a)], axis=-1)
    # top straight, heading −x
    m = (u >= straight + arc) & (u < 2.0 * straight + arc)
    out[m] = np.stack([half - (u[m] - straight - arc), np.full(m.sum(), radius)], axis=-1)
    # left semicircle about (−half, 0), angle π/2 → 3π/2
    m = u >= 2.0 * straight + arc
    a = np.pi / 2.0 + (u[m] - 2.0 * straight - arc) / radius
    out[m] = np.stack([-half + radius * np.cos(a), radius * np.sin(a)], axis=-1)
    return out


def stadium_path(straight: float = STADIUM_STRAIGHT, radius: float = STADIUM_RADIUS,
                 spacing: float = STADIUM_SPACING) -> PolylinePath:
    """The stadium (module docstring) as a closed polyline with about ``spacing`` m between
    vertices; arc length 0 at (0, −radius)."""
    length = 2.0 * straight + 2.0 * np.pi * radius
    count = int(np.ceil(length / spacing))
    return PolylinePath(stadium_point(np.arange(count) * (length / count), straight, radius),
                        closed=True)


def circle_path(radius: float, centre: Sequence[float] = (0.0, 0.0),
                spacing: float = STADIUM_SPACING) -> PolylinePath:
    """A circle of ``radius`` (m) about ``centre`` (m) as a closed polyline with about
    ``spacing`` m between vertices, counter-clockwise; arc length 0 at the top, centre +
    (0, radius), heading −x. Length 2π·radius (the chord error is spacing² / (8·radius))."""
    if not radius > 0.0:
        raise ValueError(f"circle radius must be > 0, got {radius}")
    count = max(int(np.ceil(2.0 * np.pi * radius / spacing)), 3)
    a = np.pi / 2.0 + np.arange(count) * (2.0 * np.pi / count)
    c = np.asarray(centre, dtype=float)
    return PolylinePath(c + radius * np.stack([np.cos(a), np.sin(a)], axis=-1), closed=True)


def sphero_circle_path() -> PolylinePath:
    """The Sphero's Table 4 path: :func:`circle_path` of radius :data:`SPHERO_CIRCLE_RADIUS`
    about the origin, from (0, 0.4 m) heading −x, counter-clockwise."""
    return circle_path(SPHERO_CIRCLE_RADIUS)


def waypoint_path(waypoints: Sequence[Sequence[float]], closed: bool = False) -> PolylinePath:
    """A path straight through the ``waypoints`` [[x, y], …] (m)."""
    return PolylinePath(waypoints, closed=closed)


#: LapProgress searches the closest point within this arc length (m) of the last one: well
#: above a control step's travel (≤ 0.04 m for the diff-drive at 1 m/s), well below the arc
#: between the two branches at a crossing of the paths we use (a figure-eight's is L/2).
LAP_SEARCH_M = 0.5
#: ... unless the closest point of the whole path is nearer by more than this (m): the robot
#: left the branch it was on (the closest-point progress of before takes over).
LAP_REACQUIRE_M = 0.05


class LapProgress:
    """Arc length (m) advanced along ``path`` since ``start_xy`` [2], following the path
    locally.

    The start is the closest path point; each update projects onto the path points within
    ``search_m`` of arc length of the previous projection (:meth:`PolylinePath.closest_near`),
    so a path that crosses itself is followed along the branch being driven instead of jumping
    to the other one at the crossing; if the closest point of the whole path is nearer than
    that local one by more than ``reacquire_m``, the projection moves there. Where the robot
    stays near the path and the path's other parts are further than ``search_m`` of arc away
    (the stadium, a circle), this is the global closest point, number for number.

    On a closed path each update's change is wrapped to [−L/2, L/2), so crossing s = 0 counts
    as progress and driving backwards as negative progress; a lap is complete once the progress
    reaches L. On an open path the progress is s − s_start and the lap completes at the path's
    end.
    """

    def __init__(self, path: PolylinePath, start_xy: np.ndarray,
                 search_m: float = LAP_SEARCH_M, reacquire_m: float = LAP_REACQUIRE_M) -> None:
        if not (search_m > 0.0 and reacquire_m >= 0.0):
            raise ValueError(f"lap search window must be > 0 and re-acquire margin >= 0 m, "
                             f"got {search_m} and {reacquire_m}")
        self.path = path
        self.search_m = search_m
        self.reacquire_m = reacquire_m
        self.start_s = float(path.closest(np.asarray(start_xy, dtype=float))[0])
        self._last_s = self.start_s
        self.progress = 0.0
        #: Updates where the whole path's closest point took over from the local one.
        self.reacquired = 0

    @property
    def target(self) -> float:
        """Progress (m) that completes the lap."""
        return self.path.length if self.path.closed else self.path.length - self.start_s

    @property
    def complete(self) -> bool:
        return self.progress >= self.target

    def update(self, xy: np.ndarray) -> float:
        """Advance with the position ``xy`` [2] (m); returns the total progress (m)."""
        xy = np.asarray(xy, dtype=float)
        s, d_local, s_all, d_all = self.path.closest_near(xy, self._last_s, self.search_m)
        if d_local > d_all + self.reacquire_m:
            self.reacquired += 1
            s = s_all
        delta = s - self._last_s
        if self.path.closed:
            length = self.path.length
            delta = (delta + length / 2.0) % length - length / 2.0
        self.progress += delta
        self._last_s = s
        return self.progress


class CircleReference:
    """p_ref(t) = centre + radius·(cos 2πt/period, sin 2πt/period, 0) (m, t in s)."""

    def __init__(self, radius: float = CIRCLE_RADIUS, period: float = CIRCLE_PERIOD,
                 centre: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        self.radius = radius
        self.period = period
        self.centre = np.asarray(centre, dtype=float)

    def position(self, t: np.ndarray) -> np.ndarray:
        """Reference positions [..., 3] (m) at times ``t`` [...] (s)."""
        phase = 2.0 * np.pi * np.asarray(t, dtype=float) / self.period
        ring = np.stack([np.cos(phase), np.sin(phase), np.zeros_like(phase)], axis=-1)
        return self.centre + self.radius * ring


class HoverReference:
    """A fixed goal position [3] (m) at every time."""

    def __init__(self, goal: Sequence[float]) -> None:
        self.goal = np.asarray(goal, dtype=float)
        if self.goal.shape != (3,):
            raise ValueError(f"a hover goal needs 3 values [x, y, z], got {self.goal.shape}")

    def position(self, t: np.ndarray) -> np.ndarray:
        """The goal repeated: [..., 3] (m) for times ``t`` [...] (s)."""
        t = np.asarray(t, dtype=float)
        return np.broadcast_to(self.goal, t.shape + (3,)).copy()
