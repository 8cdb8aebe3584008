"""Quadrotor wind fields: the translational disturbance d (N, world frame) of the paper's
quadrotor model (DESIGN.md "Task geometry"; the paper gives no parameters, these are ours).

Every field has ``reset(seed)``, ``force(p, t, step) -> d`` and ``advance(dt)``:

- ``force`` is pure given the field's internal state (calling it twice gives the same value), so
  the simulator can use it both to step and to report ``env_factors()``; ``p`` is a position
  [..., 3] (m), ``t`` the sim time (s), ``step`` the control-step index since the reset, and the
  result has the shape of ``p``.
- ``advance(dt)`` moves the field's internal random state on by one control step of ``dt`` s
  (only the fan's Brownian noise uses it; a no-op elsewhere).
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

PIECEWISE_BOUNDARY_X = 0.0  # m
PIECEWISE_LOW = 0.0  # N, for x < boundary
PIECEWISE_HIGH = 2.0  # N, for x >= boundary

WIND_NAMES = ("constant", "sinusoidal", "fan", "piecewise")


def _along_x(p: np.ndarray, d_x) -> np.ndarray:
    """A force [..., 3] with x-component ``d_x`` (scalar or [...]) and zero y, z."""
    p = np.asarray(p, dtype=float)
    d = np.zeros_like(p)
    d[..., 0] = d_x
    return d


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
    """d = [d_x, 0, 0] N everywhere. ``d_x=None`` draws d_x ~ U(TRAIN_WIND_X_RANGE) at reset."""

    def __init__(self, d_x: float | None = 0.0) -> None:
        self._fixed = d_x
        self.d_x = 0.0 if d_x is None else float(d_x)

    def reset(self, seed: int) -> None:
        if self._fixed is None:
            self.d_x = float(np.random.default_rng(seed).uniform(*TRAIN_WIND_X_RANGE))

    def force(self, p: np.ndarray, t: float, step: int) -> np.ndarray:
        return _along_x(p, self.d_x)


class SinusoidalWind(WindField):
    """d_x = mean + amplitude·sin(2π t_k / period + φ), φ ~ U[0, 2π) from the seed.

    The value is updated every ``hold_steps`` control steps and held in between:
    t_k = (step // hold_steps)·hold_steps·dt, the time of the latest update. It is a function of
    the control-step index only (``t`` is not used), so held values are bit-identical.
    """

    def __init__(self, mean: float = SINE_MEAN, amplitude: float = SINE_AMPLITUDE,
                 period: float = SINE_PERIOD, hold_steps: int = SINE_HOLD_STEPS,
                 dt: float = DT) -> None:
        self.mean = mean
        self.amplitude = amplitude
        self.period = period
        self.hold_steps = hold_steps
        self.dt = dt
        self.phase = 0.0

    def reset(self, seed: int) -> None:
        self.phase = float(np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi))

    def force(self, p: np.ndarray, t: float, step: int) -> np.ndarray:
        t_update = (step // self.hold_steps) * self.hold_steps * self.dt
        d_x = self.mean + self.amplitude * np.sin(2.0 * np.pi * t_update / self.period
                                                  + self.phase)
        return _along_x(p, d_x)


def fan_air_speed(p: np.ndarray) -> np.ndarray:
    """Air speed (m/s) of the fan jet at positions ``p`` [..., 3] (m); shape [...].

    With c the fan position and e its blowing direction, s = (p − c)·e is the distance downstream
    and r = |(p − c) − s·e| the distance from the jet axis. The jet radius widens linearly,
    R(s) = 0.2 m + s·tan 15°, and

        speed = 10 m/s · exp(−0.6/m · s) · exp(−4 · max(0, r − R(s)) / R(s))   for s ≥ 0,
        speed = 0                                                          for s < 0 (behind it),

    i.e. the full (longitudinally decaying) speed inside the jet cone, falling off by e⁻⁴ per jet
    radius outside it.
    """
    rel = np.asarray(p, dtype=float) - np.asarray(FAN_POSITION)
    e = np.asarray(FAN_DIRECTION)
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
    3-axis Brownian motion of intensity 0.5 N/√s: n = 0 at reset, and each control step
    ``advance(dt)`` adds 0.5·√dt·ξ, ξ ~ N(0, I₃), drawn from the seed's generator.
    """

    def __init__(self, noise: float = FAN_NOISE) -> None:
        self.noise_intensity = noise
        self.noise = np.zeros(3)
        self._rng = np.random.default_rng(0)

    def reset(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)
        self.noise = np.zeros(3)

    def force(self, p: np.ndarray, t: float, step: int) -> np.ndarray:
        speed = fan_air_speed(p)
        return FAN_DRAG * speed[..., None] * np.asarray(FAN_DIRECTION) + self.noise

    def advance(self, dt: float) -> None:
        self.noise = self.noise + self.noise_intensity * np.sqrt(dt) * self._rng.standard_normal(3)


class PiecewiseWind(WindField):
    """d_x = 0 N for x < 0 and 2 N for x ≥ 0."""

    def force(self, p: np.ndarray, t: float, step: int) -> np.ndarray:
        x = np.asarray(p, dtype=float)[..., 0]
        return _along_x(p, np.where(x >= PIECEWISE_BOUNDARY_X, PIECEWISE_HIGH, PIECEWISE_LOW))


def make_wind(name: str, **options) -> WindField:
    """Build a wind field by name (``constant``, ``sinusoidal``, ``fan``, ``piecewise``);
    ``options`` go to its constructor (e.g. ``d_x=3.5`` for ``constant``)."""
    classes = {"constant": ConstantWind, "sinusoidal": SinusoidalWind, "fan": FanWind,
               "piecewise": PiecewiseWind}
    if name not in classes:
        raise ValueError(f"unknown wind field {name!r}; choose one of {', '.join(WIND_NAMES)}")
    return classes[name](**options)
