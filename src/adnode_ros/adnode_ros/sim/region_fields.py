"""A user-drawn friction layout: a list of rectangles and discs of given slipperiness t over a
default, for scenario files (``field: {name: regions, ...}``).

Regions are checked in order and the last one containing a point wins, so a layout can be
drawn like layers: a slippery rectangle, then a non-slippery disc cut out of it. It implements
the :class:`~adnode_ros.sim.friction_fields.FrictionField` protocol (deterministic in time).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from adnode_ros.sim.friction_fields import friction_from_t

REGION_SHAPES = ("rect", "circle")


@dataclass(frozen=True)
class Region:
    """One region: ``rect`` = (x_min, y_min, x_max, y_max) or ``circle`` = (x_c, y_c, radius),
    all in m (arena frame), with slipperiness ``t`` ∈ [0, 1] inside."""

    shape: str
    bounds: tuple[float, ...]
    t: float

    def __post_init__(self) -> None:
        if self.shape not in REGION_SHAPES:
            raise ValueError(f"region shape must be one of {', '.join(REGION_SHAPES)}, "
                             f"got {self.shape!r}")
        if self.shape == "rect" and (len(self.bounds) != 4 or self.bounds[0] >= self.bounds[2]
                                     or self.bounds[1] >= self.bounds[3]):
            raise ValueError(f"rect needs [x_min, y_min, x_max, y_max] with min < max, got "
                             f"{list(self.bounds)}")
        if self.shape == "circle" and (len(self.bounds) != 3 or self.bounds[2] <= 0.0):
            raise ValueError(f"circle needs [x_centre, y_centre, radius > 0], got "
                             f"{list(self.bounds)}")
        if not 0.0 <= self.t <= 1.0:
            raise ValueError(f"region t must lie in [0, 1], got {self.t}")

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Whether each point of ``xy`` [..., 2] (m) lies inside (edges included) [...]."""
        x, y = xy[..., 0], xy[..., 1]
        b = self.bounds
        if self.shape == "rect":
            return (x >= b[0]) & (x <= b[2]) & (y >= b[1]) & (y <= b[3])
        return (x - b[0]) ** 2 + (y - b[1]) ** 2 <= b[2] ** 2


class RegionField:
    """Slipperiness ``default`` everywhere except inside ``regions`` (the last match wins)."""

    name = "regions"

    def __init__(self, regions: Sequence[Region], default: float = 0.0) -> None:
        if not 0.0 <= default <= 1.0:
            raise ValueError(f"regions field: default t must lie in [0, 1], got {default}")
        self.regions = tuple(regions)
        self.default = float(default)

    def reset(self, seed: int) -> None:
        """Start an episode (the layout has no randomness)."""

    def t_at(self, xy: np.ndarray, step: int) -> float | np.ndarray:
        """t [...] at ``xy`` [..., 2] (m); a float for a single point [2]."""
        xy = np.asarray(xy, dtype=float)
        t = np.full(xy.shape[:-1], self.default)
        for region in self.regions:
            t = np.where(region.contains(xy), region.t, t)
        return float(t) if xy.ndim == 1 else t

    def friction_at(self, xy: np.ndarray, step: int) -> np.ndarray:
        """Friction triplet [..., 3] (sliding, torsional, rolling) at ``xy`` [..., 2] (m)."""
        return friction_from_t(self.t_at(xy, step))
