"""Quadrotor wind fields: the translational disturbance d (N, world frame) of the paper's
quadrotor model (docs/architecture.md "Task geometry"; the paper gives no parameters, these are
ours).

Every field has ``reset(seed)``, ``force(p, t, step) -> d`` and ``advance(dt)``:

- ``force`` is pure given the field's internal state (calling it twice gives the same value), so
  the simulator can use it both to step and to report ``env_factors()``; ``p`` is a position
  [..., 3] (m), ``t`` the sim time (s), ``step`` the control-step index since the reset, and the
  result has the shape of ``p``.
- ``advance(dt)`` moves the field's internal random state on by one control step of ``dt`` s
  (only the fan's Brownian noise uses it; a no-op elsewhere).

Beyond the paper's x-axis fields (scenario YAML ``wind:``, README "Scenarios"): ``constant``
takes a vector ``force`` [3] (N); ``sinusoidal`` and ``piecewise`` a ``direction`` [3] their
force acts along; ``fan`` a ``direction`` [3] it blows along and a ``position`` [3] (m); and
``gust`` is a step in time, ``force`` [3] (N) from ``start_s`` for ``duration_s``, zero outside;
``step`` blows ``before`` [3] (N) until ``at_s`` and ``after`` [3] from then on (the online
switching experiment).
The fan's Brownian noise blows along the fan's direction by default (the paper's wind is a
force along x); ``noise_axes: xyz`` puts it on all three axes (as every fan did before
2026-12-23). A direction is any non-zero vector, normalised. Without these keys every field is
the paper's x-axis one. The fan and the piecewise field with a direction or position are
subclasses (:class:`DirectedFanWind`, :class:`DirectedPiecewiseWind`), so code that specialises
the fixed geometry by exact type (the batched oracle) takes its generic path for them.
"""

from __future__ import annotations

import numpy as np

from adnode_ros.robots.quadrotor import DT

#: Training data draws a constant d_x (N) from this range.
TRAIN_WIND_X_RANGE = (-1.0, 1.0)
#: Constant d_x (N) of the online-learning experiment.
ONLINE_LEARNING_WIND_X = 3.5

SINE_MEAN = 1.5  # N
SINE_AMPLITUDE = 1.0  # N
SINE_PERIOD = 2.0  # s
SINE_HOLD_STEPS = 10  # control steps between updates

FAN_POSITION = (-1.0, 0.0, 0.0)  # m
FAN_DIRECTION = (1.0, 0.0, 0.0)  # unit vector the jet blows along
FAN_RADIUS = 0.2  # m, jet radius at the fan
FAN_SPREAD_TAN = float(np.tan(np.deg2rad(15.0)))  # widening of the jet radius per m downstream
FAN_LATERAL_DECAY = 4.0  # e-folds per jet radius outside the jet
FAN_LONGITUDINAL_DECAY = 0.6  # 1/m
FAN_PEAK_AIR_SPEED = 10.0  # m/s
FAN_DRAG = 0.2  # N·s/m, force per unit air speed
FAN_NOISE = 0.5  # N/√s, Brownian noise intensity per axis
#: Where the fan's noise blows: along the fan's direction (default) or on all three axes.
FAN_NOISE_AXES = ("fan", "xyz")

PIECEWISE_BOUNDARY_X = 0.0  # m
PIECEWISE_LOW = 0.0  # N, for x < boundary
PIECEWISE_HIGH = 2.0  # N, for x >= boundary

WIND_NAMES = ("constant", "sinusoidal", "fan", "piecewise", "gust", "step")
#: A gust is on at the control steps whose start time lies in [start_s, start_s + duration_s),
#: compared to within this (s), so start_s = k·dt starts it at step k despite rounding.
GUST_TIME_TOLERANCE_S = 1e-9


def _along_x(p: np.ndarray, d_x) -> np.ndarray:
    """A force [..., 3] with x-component ``d_x`` (scalar or [...]) and zero y, z."""
    p = np.asarray(p, dtype=float)
    d = np.zeros_like(p)
    d[..., 0] = d_x
    return d


def _along(p: np.ndarray, value, direction: np.ndarray) -> np.ndarray:
    """A force [..., 3] of size ``value`` (scalar or [...]) along the unit ``direction`` [3]."""
    p = np.asarray(p, dtype=float)
    return np.asarray(value, dtype=float)[..., None] * direction + np.zeros_like(p)


def wind_vector(name: str, value) -> np.ndarray:
    """``value`` as a force or position [3] (x, y, z); ValueError naming ``name`` unless it is
    3 finite numbers."""
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        v = None
    if v is None or v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be 3 finite numbers [x, y, z], got {value!r}")
    return v


def unit_direction(name: str, value) -> np.ndarray:
    """``value`` [3] normalised; ValueError naming ``name`` unless 3 finite numbers, not all
    zero."""
    v = wind_vector(name, value)
    norm = float(np.linalg.norm(v))
    if norm == 0.0:
        raise ValueError(f"{name} must not be the zero vector, got {value!r}")
    return v / norm


class WindField:
    """Base class of the fields: the interface, with no random state."""

    def reset(self, seed: int) -> None:
        """Start an episode; random parts are drawn from ``seed``."""

    def force(self, p: np.ndarray, t: float, step: int) -> np.ndarray:
        """Wind force d [..., 3] (N, world) at positions ``p`` [..., 3] (m)."""
        raise NotImplementedError

    def advance(self, dt: float) -> None:
        """Move the internal random state on by one control step of ``dt`` s."""


class ConstantWind(WindField):
    """d = [d_x, 0, 0] N everywhere. ``d_x=None`` draws d_x ~ U(TRAIN_WIND_X_RANGE) at reset.
    Or ``force`` = [d_x, d_y, d_z] (N), the same everywhere and at every time (then no d_x)."""

    def __init__(self, d_x: float | None = 0.0, force=None) -> None:
        self.vector = None if force is None else wind_vector("constant wind force", force)
        if self.vector is not None and d_x != 0.0:
            raise ValueError("constant wind: give d_x or force [x, y, z], not both")
        if d_x is not None and (isinstance(d_x, bool) or not isinstance(d_x, (int, float))
                                or not np.isfinite(d_x)):
            raise ValueError(f"constant wind d_x must be a finite number or None, got {d_x!r}")
        self._fixed = d_x
        self.d_x = 0.0 if d_x is None else float(d_x)

    def reset(self, seed: int) -> None:
        if self._fixed is None:
            self.d_x = float(np.random.default_rng(seed).uniform(*TRAIN_WIND_X_RANGE))

    def force(self, p: np.ndarray, t: float, step: int) -> np.ndarray:
        if self.vector is not None:
            return np.zeros_like(np.asarray(p, dtype=float)) + self.vector
        return _along_x(p, self.d_x)


class SinusoidalWind(WindField):
    """d_x = mean + amplitude·sin(2π t_k / period + φ), φ ~ U[0, 2π) from the seed.

    The value is updated every ``hold_steps`` control steps and held in between:
    t_k = (step // hold_steps)·hold_steps·dt, the time of the latest update. It is a function of
    the control-step index only (``t`` is not used), so held values are bit-identical.
    With ``direction`` [3] the force acts along that unit vector instead of +x.
    """

    def __init__(self, mean: float = SINE_MEAN, amplitude: float = SINE_AMPLITUDE,
                 period: float = SINE_PERIOD, hold_steps: int = SINE_HOLD_STEPS,
                 dt: float = DT, direction=None) -> None:
        if not (period > 0 and dt > 0) or isinstance(hold_steps, bool) or \
                not isinstance(hold_steps, int) or hold_steps < 1:
            raise ValueError(f"sinusoidal wind: period and dt must be > 0 s and hold_steps an "
                             f"integer >= 1, got {period}, {dt}, {hold_steps!r}")
        self.mean = mean
        self.amplitude = amplitude
        self.period = period
        self.hold_steps = hold_steps
        self.dt = dt
        self.direction = None if direction is None else unit_direction(
            "sinusoidal wind direction", direction)
        self.phase = 0.0

    def reset(self, seed: int) -> None:
        self.phase = float(np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi))

    def force(self, p: np.ndarray, t: float, step: int) -> np.ndarray:
        t_update = (step // self.hold_steps) * self.hold_steps * self.dt
        d_x = self.mean + self.amplitude * np.sin(2.0 * np.pi * t_update / self.period
                                                  + self.phase)
        if self.direction is not None:
            return _along(p, d_x, self.direction)
        return _along_x(p, d_x)


def fan_air_speed(p: np.ndarray, position=FAN_POSITION, direction=FAN_DIRECTION
                  ) -> np.ndarray:
    """Air speed (m/s) of the fan jet at positions ``p`` [..., 3] (m); shape [...]; the fan at
    ``position`` [3] (m) blowing along the unit vector ``direction`` [3] (default: the paper's).

    With c the fan position and e its blowing direction, s = (p − c)·e is the distance downstream
    and r = |(p − c) − s·e| the distance from the jet axis. The jet radius widens linearly,
    R(s) = 0.2 m + s·tan 15°, and

        speed = 10 m/s · exp(−0.6/m · s) · exp(−4 · max(0, r − R(s)) / R(s))   for s ≥ 0,
        speed = 0                                                          for s < 0 (behind it),

    i.e. the full (longitudinally decaying) speed inside the jet cone, falling off by e⁻⁴ per jet
    radius outside it.
    """
    rel = np.asarray(p, dtype=float) - np.asarray(position)
    e = np.asarray(direction)
    s = rel @ e
    r = np.linalg.norm(rel - s[..., None] * e, axis=-1)
    s_down = np.maximum(s, 0.0)
    radius = FAN_RADIUS + s_down * FAN_SPREAD_TAN
    lateral = np.exp(-FAN_LATERAL_DECAY * np.maximum(0.0, r - radius) / radius)
    speed = FAN_PEAK_AIR_SPEED * np.exp(-FAN_LONGITUDINAL_DECAY * s_down) * lateral
    return np.where(s >= 0.0, speed, 0.0)


class FanWind(WindField):
    """A fan at (−1, 0, 0) m blowing along +x plus Brownian noise.

    d = 0.2 N·s/m · speed(p) · e + n, with ``speed`` from :func:`fan_air_speed` and n [3] (N) a
    Brownian motion of intensity 0.5 N/√s, n = 0 at reset, drawn from the seed's generator:

    * ``noise_axes="fan"`` (the default; the paper's wind is "a disturbance force along the
      x-direction"): along the fan's direction e only, each control step ``advance(dt)`` adds
      0.5·√dt·ξ·e, ξ ~ N(0, 1);
    * ``noise_axes="xyz"``: on all three axes, each step adds 0.5·√dt·ξ, ξ ~ N(0, I₃) (a
      scenario key: winds from every direction).
    """

    def __init__(self, noise: float = FAN_NOISE, noise_axes: str = "fan") -> None:
        if noise_axes not in FAN_NOISE_AXES:
            raise ValueError(f"fan noise_axes must be one of {', '.join(FAN_NOISE_AXES)}, got "
                             f"{noise_axes!r}")
        self.noise_intensity = noise
        self.noise_axes = noise_axes
        self.noise = np.zeros(3)
        self._rng = np.random.default_rng(0)

    @property
    def blowing_direction(self) -> np.ndarray:
        """e [3], the unit vector the jet (and its noise, with ``noise_axes="fan"``) blows
        along."""
        return np.asarray(FAN_DIRECTION, dtype=float)

    def reset(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)
        self.noise = np.zeros(3)

    def force(self, p: np.ndarray, t: float, step: int) -> np.ndarray:
        speed = fan_air_speed(p)
        return FAN_DRAG * speed[..., None] * np.asarray(FAN_DIRECTION) + self.noise

    def advance(self, dt: float) -> None:
        if self.noise_axes == "xyz":
            xi = self._rng.standard_normal(3)
        else:
            xi = self._rng.standard_normal() * self.blowing_direction
        self.noise = self.noise + self.noise_intensity * np.sqrt(dt) * xi


class DirectedFanWind(FanWind):
    """:class:`FanWind` with the fan at ``position`` [3] (m) blowing along ``direction`` [3]
    (normalised): d = 0.2 N·s/m · speed(p) · e + n."""

    def __init__(self, noise: float = FAN_NOISE, direction=FAN_DIRECTION,
                 position=FAN_POSITION, noise_axes: str = "fan") -> None:
        super().__init__(noise, noise_axes)
        self.direction = unit_direction("fan direction", direction)
        self.position = wind_vector("fan position", position)

    @property
    def blowing_direction(self) -> np.ndarray:
        return self.direction

    def force(self, p: np.ndarray, t: float, step: int) -> np.ndarray:
        speed = fan_air_speed(p, self.position, self.direction)
        return FAN_DRAG * speed[..., None] * self.direction + self.noise


class PiecewiseWind(WindField):
    """d_x = 0 N for x < 0 and 2 N for x ≥ 0."""

    def force(self, p: np.ndarray, t: float, step: int) -> np.ndarray:
        x = np.asarray(p, dtype=float)[..., 0]
        return _along_x(p, np.where(x >= PIECEWISE_BOUNDARY_X, PIECEWISE_HIGH, PIECEWISE_LOW))


class DirectedPiecewiseWind(PiecewiseWind):
    """:class:`PiecewiseWind` acting along ``direction`` [3] (normalised): 0 N for x < 0 and
    2 N for x ≥ 0 along e."""

    def __init__(self, direction) -> None:
        self.direction = unit_direction("piecewise wind direction", direction)

    def force(self, p: np.ndarray, t: float, step: int) -> np.ndarray:
        x = np.asarray(p, dtype=float)[..., 0]
        size = np.where(x >= PIECEWISE_BOUNDARY_X, PIECEWISE_HIGH, PIECEWISE_LOW)
        return _along(p, size, self.direction)


class GustWind(WindField):
    """A step in time: d = ``force`` [3] (N) at the control steps k whose start k·dt lies in
    [``start_s``, ``start_s`` + ``duration_s``), 0 N before and after; the same everywhere."""

    def __init__(self, force, start_s: float, duration_s: float, dt: float = DT) -> None:
        self.vector = wind_vector("gust force", force)
        for key, value in (("start_s", start_s), ("duration_s", duration_s)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not np.isfinite(value) or value < 0 or (key == "duration_s" and value == 0):
                raise ValueError(f"gust {key} must be a finite number of seconds "
                                 f"{'> 0' if key == 'duration_s' else '>= 0'}, got {value!r}")
        self.start_s, self.duration_s, self.dt = float(start_s), float(duration_s), dt

    def active(self, step: int) -> bool:
        """Whether the gust blows during control step ``step``."""
        t = step * self.dt
        return self.start_s - GUST_TIME_TOLERANCE_S <= t < \
            self.start_s + self.duration_s - GUST_TIME_TOLERANCE_S

    def force(self, p: np.ndarray, t: float, step: int) -> np.ndarray:
        zero = np.zeros_like(np.asarray(p, dtype=float))
        return zero + self.vector if self.active(step) else zero


class StepWind(WindField):
    """A step in time: d = ``before`` [3] (N) at the control steps k with k·dt < ``at_s`` and
    ``after`` [3] from then on; the same everywhere (the online switching experiment)."""

    def __init__(self, before, after, at_s: float, dt: float = DT) -> None:
        self.before = wind_vector("step wind before", before)
        self.after = wind_vector("step wind after", after)
        if isinstance(at_s, bool) or not isinstance(at_s, (int, float)) or \
                not np.isfinite(at_s) or at_s < 0:
            raise ValueError(f"step wind at_s must be a finite number of seconds >= 0, got "
                             f"{at_s!r}")
        self.at_s, self.dt = float(at_s), dt

    def force(self, p: np.ndarray, t: float, step: int) -> np.ndarray:
        after = step * self.dt >= self.at_s - GUST_TIME_TOLERANCE_S
        return np.zeros_like(np.asarray(p, dtype=float)) + (self.after if after else self.before)


def make_wind(name: str, **options) -> WindField:
    """Build a wind field by name (``constant``, ``sinusoidal``, ``fan``, ``piecewise``,
    ``gust``, ``step``); ``options`` go to its constructor (e.g. ``d_x=3.5`` or ``force=[0, 1,
    0]`` for
    ``constant``); a fan with ``direction`` / ``position`` and a piecewise field with
    ``direction`` are the Directed… subclasses."""
    if name == "fan" and ({"direction", "position"} & set(options)):
        return DirectedFanWind(**options)
    if name == "piecewise" and "direction" in options:
        return DirectedPiecewiseWind(**options)
    classes = {"constant": ConstantWind, "sinusoidal": SinusoidalWind, "fan": FanWind,
               "piecewise": PiecewiseWind, "gust": GustWind,
               "step": StepWind}
    if name not in classes:
        raise ValueError(f"unknown wind field {name!r}; choose one of {', '.join(WIND_NAMES)}")
    return classes[name](**options)
