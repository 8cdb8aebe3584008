"""Friction fields for the diff-drive arena: where and when the ground is slippery.

A field maps a floor position xy (m, arena frame, shape [..., 2]) and the control-step index
since the episode start to t ∈ [0, 1]; the friction triplet (sliding, torsional, rolling) is
``N + t·(S − N)`` with the non-slippery set N = [2, 0.005, 0] and the slippery set
S = [0.7, 0.04, 0.01] of the paper (``robots.diffdrive.NON_SLIPPERY`` / ``SLIPPERY``).

``make_field(name, **kw)`` builds one by name: ``uniform`` (``t=``), ``non_slippery``,
``slippery``, ``radial``, ``time_varying`` (``period_steps=``), ``quadrants``, ``stripes``,
``checkerboard``, ``switch`` (``t_before=``, ``t_after=``, ``switch_step=``).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from adnode_ros.robots.diffdrive import NON_SLIPPERY, SLIPPERY

#: Friction triplets (sliding, torsional, rolling) at t = 0 and t = 1, shape [3].
FRICTION_N = np.array(NON_SLIPPERY)
FRICTION_S = np.array(SLIPPERY)
#: Radial field: t grows linearly from the centre and saturates at this radius (m).
RADIAL_SATURATION_RADIUS = 1.0
#: Time-varying field: the allowed redraw periods (control steps).
TIME_VARYING_PERIODS = (5, 10, 20)
#: Piecewise layouts: side of a stripe / checkerboard square (m) and the arena half-size (m).
PIECEWISE_CELL = 0.5
ARENA_HALF = 1.0
PIECEWISE_LAYOUTS = ("quadrants", "stripes", "checkerboard")


def friction_from_t(t: float | np.ndarray) -> np.ndarray:
    """Friction triplet(s) [..., 3] for slipperiness t [...] (clipped to [0, 1])."""
    t = np.clip(np.asarray(t, dtype=float), 0.0, 1.0)[..., None]
    return FRICTION_N + t * (FRICTION_S - FRICTION_N)


@runtime_checkable
class FrictionField(Protocol):
    """A field: ``reset(seed)`` starts an episode; ``t_at(xy [..., 2], step) -> t [...]``."""

    name: str

    def reset(self, seed: int) -> None: ...

    def t_at(self, xy: np.ndarray, step: int) -> float | np.ndarray: ...

    def friction_at(self, xy: np.ndarray, step: int) -> np.ndarray: ...


class _FieldBase:
    """Shared ``friction_at`` and a no-op ``reset`` for deterministic fields."""

    name = "field"

    def reset(self, seed: int) -> None:
        """Start an episode (no randomness in this field)."""

    def t_at(self, xy: np.ndarray, step: int) -> float | np.ndarray:
        raise NotImplementedError

    def friction_at(self, xy: np.ndarray, step: int) -> np.ndarray:
        """Friction triplet [..., 3] (sliding, torsional, rolling) at xy [..., 2] (m)."""
        return friction_from_t(self.t_at(xy, step))

    @staticmethod
    def _out(xy: np.ndarray, t: np.ndarray) -> float | np.ndarray:
        """A float for a single point [2], else an array [...]."""
        return float(t) if np.ndim(xy) == 1 else t


class UniformField(_FieldBase):
    """The same t everywhere and always (0 = non-slippery, 1 = slippery)."""

    def __init__(self, t: float = 0.0, name: str = "uniform") -> None:
        if not 0.0 <= t <= 1.0:
            raise ValueError(f"uniform field: t must lie in [0, 1], got {t}")
        self.t = float(t)
        self.name = name

    def t_at(self, xy: np.ndarray, step: int) -> float | np.ndarray:
        xy = np.asarray(xy, dtype=float)
        return self._out(xy, np.full(xy.shape[:-1], self.t))


class RadialField(_FieldBase):
    """Non-slippery at the centre, slippery from r = 1 m outwards: t = min(r / 1 m, 1)."""

    name = "radial"

    def t_at(self, xy: np.ndarray, step: int) -> float | np.ndarray:
        xy = np.asarray(xy, dtype=float)
        r = np.linalg.norm(xy, axis=-1)
        return self._out(xy, np.minimum(r / RADIAL_SATURATION_RADIUS, 1.0))


class TimeVaryingField(_FieldBase):
    """t ~ U[0, 1] redrawn every ``period_steps`` control steps, the same everywhere.

    The draw for block b = step // period_steps comes from the generator seeded with
    (seed, b), so any step can be looked up in any order and the same seed repeats the sequence.
    """

    name = "time_varying"

    def __init__(self, period_steps: int = 10, seed: int = 0) -> None:
        if period_steps not in TIME_VARYING_PERIODS:
            raise ValueError(f"time-varying field: period_steps must be one of "
                             f"{TIME_VARYING_PERIODS}, got {period_steps}")
        self.period_steps = int(period_steps)
        self.reset(seed)

    def reset(self, seed: int) -> None:
        """Start an episode whose draws follow from ``seed``."""
        self.seed = int(seed)
        self._block = -1
        self._t = 0.0

    def t_at(self, xy: np.ndarray, step: int) -> float | np.ndarray:
        block = int(step) // self.period_steps
        if block != self._block:
            self._block = block
            self._t = float(np.random.default_rng((self.seed, block)).random())
        xy = np.asarray(xy, dtype=float)
        return self._out(xy, np.full(xy.shape[:-1], self._t))


class SwitchingField(_FieldBase):
    """Uniform ground that changes once: t = ``t_before`` for steps < ``switch_step``, then
    ``t_after`` (e.g. non-slippery → slippery at step 15, the held-out test of issue 3)."""

    name = "switch"

    def __init__(self, t_before: float = 0.0, t_after: float = 1.0, switch_step: int = 15
                 ) -> None:
        if switch_step < 0:
            raise ValueError(f"switch field: switch_step must be >= 0, got {switch_step}")
        self.t_before, self.t_after = float(t_before), float(t_after)
        self.switch_step = int(switch_step)

    def t_at(self, xy: np.ndarray, step: int) -> float | np.ndarray:
        xy = np.asarray(xy, dtype=float)
        t = self.t_before if step < self.switch_step else self.t_after
        return self._out(xy, np.full(xy.shape[:-1], t))


class PiecewiseField(_FieldBase):
    """Named region maps of N (t = 0) and S (t = 1) over the arena; each layout has both
    frictions on either side of the lines x = 0 and (except stripes) y = 0.

    - ``quadrants``: S where x·y ≥ 0 (first and third quadrants), N elsewhere.
    - ``stripes``: bands 0.5 m wide along y, cut at x = -1, -0.5, 0, 0.5, 1; from x = -1 upwards
      they alternate N, S, N, S (so S on [-0.5, 0) and [0.5, 1), N on [0, 0.5)).
    - ``checkerboard``: 0.5 m squares aligned to the arena's corner (-1, -1), which is N;
      S where floor((x + 1)/0.5) + floor((y + 1)/0.5) is odd.
    Points outside the arena continue the pattern.
    """

    def __init__(self, layout: str) -> None:
        if layout not in PIECEWISE_LAYOUTS:
            raise ValueError(f"unknown piecewise layout {layout!r}; choose one of "
                             f"{', '.join(PIECEWISE_LAYOUTS)}")
        self.name = layout

    def t_at(self, xy: np.ndarray, step: int) -> float | np.ndarray:
        xy = np.asarray(xy, dtype=float)
        x, y = xy[..., 0], xy[..., 1]
        if self.name == "quadrants":
            slippery = x * y >= 0.0
        else:
            col = np.floor((x + ARENA_HALF) / PIECEWISE_CELL).astype(int)
            if self.name == "stripes":
                slippery = col % 2 == 1
            else:
                row = np.floor((y + ARENA_HALF) / PIECEWISE_CELL).astype(int)
                slippery = (col + row) % 2 == 1
        return self._out(xy, slippery.astype(float))


FIELD_NAMES = ("uniform", "non_slippery", "slippery", "radial", "time_varying", "switch",
               *PIECEWISE_LAYOUTS)


def make_field(name: str, **kw) -> FrictionField:
    """Build a field by name (see the module docstring); ValueError for unknown names.

    ``uniform`` takes ``t`` (default 0); ``time_varying`` takes ``period_steps`` (5, 10 or 20)
    and ``seed``; the others take no options.
    """
    if name == "uniform":
        return UniformField(**kw)
    if name == "non_slippery":
        return UniformField(0.0, name=name, **kw)
    if name == "slippery":
        return UniformField(1.0, name=name, **kw)
    if name == "radial":
        return RadialField(**kw)
    if name == "time_varying":
        return TimeVaryingField(**kw)
    if name == "switch":
        return SwitchingField(**kw)
    if name in PIECEWISE_LAYOUTS:
        return PiecewiseField(name, **kw)
    raise ValueError(f"unknown friction field {name!r}; choose one of {', '.join(FIELD_NAMES)}")
