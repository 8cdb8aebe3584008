"""A batched torch copy of the quadrotor simulator (:mod:`adnode_ros.sim.quadrotor`), and the
oracle motion model MPPI plans with on it.

The equations are the simulator's, term for term: per 0.02 s control step ``params.substeps``
(10) substeps of h = 2 ms, each running the PI body-rate loop, the X mixer with every motor
clipped to [motor_min, motor_max] and mapped back to the applied wrench, RK4 of (p, v, q, ω)
with the wrench and the wind force held, q renormalised and the PI integral advanced by forward
Euler. The wind force is evaluated once per control step at each sample's position and the
control-step index, as the simulator does (:func:`wind_force`). In float64 the oracle matches
the simulator to rounding (tests/unit/test_quadrotor_oracle.py: ≤ 1e-5 m over 50 steps).

Shapes: N samples; positions / velocities / body rates / PI integrals [N, 3], quaternions
[N, 4] ([w, x, y, z]), actions [N, 4] = [u_f (N), ω_des (rad/s, body)], forces [N, 3] (N, world).

Speed: in eager mode one control step is about 200 small tensor operations per substep, so a
rollout costs about the same for N = 1 and N = 1024 (≈ 0.3 s for H 40 on one core). The oracle
therefore runs :func:`control_step` through ``torch.compile`` (one fused C++ loop; ≈ 6× faster,
compiled once per process and dtype, cached on disk by inductor), falling back to eager mode with
a warning where compilation fails (e.g. no C++ compiler).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from adnode_ros.robots.quadrotor import DT, GRAVITY, SPEC, QuadrotorParams
from adnode_ros.sim.quadrotor import DEFAULT_PARAMS, QuadrotorSim, mixer_matrix
from adnode_ros.sim.wind_fields import (
    FAN_DIRECTION,
    FAN_DRAG,
    FAN_LATERAL_DECAY,
    FAN_LONGITUDINAL_DECAY,
    FAN_PEAK_AIR_SPEED,
    FAN_POSITION,
    FAN_RADIUS,
    FAN_SPREAD_TAN,
    PIECEWISE_BOUNDARY_X,
    PIECEWISE_HIGH,
    PIECEWISE_LOW,
    ConstantWind,
    FanWind,
    PiecewiseWind,
    SinusoidalWind,
    WindField,
)

#: Name the oracle's episodes are recorded under (``EpisodeRunner`` reads ``kind``).
ORACLE_KIND = "oracle"


@dataclass(frozen=True)
class TorchQuadrotorParams:
    """The simulator's parameters as tensors on one device / dtype (built once per planner)."""

    params: QuadrotorParams
    inertia: torch.Tensor  # [3] kg·m²
    kp: torch.Tensor  # [3] 1/s
    ki: torch.Tensor  # [3] 1/s²
    mixer_t: torch.Tensor  # [4, 4]: wrench = thrusts @ mixer_t
    mixer_inv_t: torch.Tensor  # [4, 4]: thrusts = wrench @ mixer_inv_t
    gravity: torch.Tensor  # [3] m/s²

    @classmethod
    def build(cls, params: QuadrotorParams = DEFAULT_PARAMS, dtype: torch.dtype = torch.float64,
              device: torch.device | str = "cpu") -> TorchQuadrotorParams:
        def t(x) -> torch.Tensor:
            return torch.as_tensor(np.asarray(x, dtype=float), dtype=dtype, device=device)

        mixer = mixer_matrix(params)
        return cls(params, t(params.inertia), t(params.kp_rate), t(params.ki_rate),
                   t(mixer.T), t(np.linalg.inv(mixer).T), t([0.0, 0.0, -GRAVITY]))


def _body_z_axis(q: torch.Tensor) -> torch.Tensor:
    """R e₃ [N, 3] for unit quaternions q [N, 4]."""
    w, x, y, z = q.unbind(-1)
    return torch.stack([2.0 * (x * z + w * y), 2.0 * (y * z - w * x),
                        1.0 - 2.0 * (x * x + y * y)], dim=-1)


def _quat_rate(q: torch.Tensor, omega: torch.Tensor) -> torch.Tensor:
    """q̇ = ½ q ⊗ [0, ω] [N, 4] for q [N, 4], ω [N, 3] (body)."""
    qw, qv = q[..., :1], q[..., 1:]
    w = -(qv * omega).sum(dim=-1, keepdim=True)
    v = qw * omega + torch.linalg.cross(qv, omega, dim=-1)
    return 0.5 * torch.cat([w, v], dim=-1)


def substep(p: torch.Tensor, v: torch.Tensor, q: torch.Tensor, omega: torch.Tensor,
            integ: torch.Tensor, action: torch.Tensor, wind_force: torch.Tensor,
            tp: TorchQuadrotorParams):
    """One 500 Hz substep: :func:`adnode_ros.sim.quadrotor.substep` batched in torch.

    Returns (p, v, q, omega, integ, motor thrusts [N, 4] (N)) after the substep.
    """
    params = tp.params
    h = DT / params.substeps
    omega_des = action[..., 1:]
    err = omega_des - omega
    tau_cmd = tp.inertia * (tp.kp * err + tp.ki * integ)
    f_cmd = action[..., :1] + params.mass * GRAVITY
    thrusts = torch.clamp(torch.cat([f_cmd, tau_cmd], dim=-1) @ tp.mixer_inv_t,
                          params.motor_min, params.motor_max)
    wrench = thrusts @ tp.mixer_t
    f_total, tau = wrench[..., :1], wrench[..., 1:]
    lin = wind_force / params.mass + tp.gravity  # the thrust-free part of v̇, held

    # the rigid body's (ṗ, v̇, q̇, ω̇) as in rigid_body_derivative; ṗ = v
    def acc(qs):
        return lin + _body_z_axis(qs) * (f_total / params.mass)

    def omega_dot(ws):
        return (tau - torch.linalg.cross(ws, tp.inertia * ws, dim=-1)) / tp.inertia

    k1 = (v, acc(q), _quat_rate(q, omega), omega_dot(omega))
    s2 = (v + 0.5 * h * k1[1], q + 0.5 * h * k1[2], omega + 0.5 * h * k1[3])
    k2 = (s2[0], acc(s2[1]), _quat_rate(s2[1], s2[2]), omega_dot(s2[2]))
    s3 = (v + 0.5 * h * k2[1], q + 0.5 * h * k2[2], omega + 0.5 * h * k2[3])
    k3 = (s3[0], acc(s3[1]), _quat_rate(s3[1], s3[2]), omega_dot(s3[2]))
    s4 = (v + h * k3[1], q + h * k3[2], omega + h * k3[3])
    k4 = (s4[0], acc(s4[1]), _quat_rate(s4[1], s4[2]), omega_dot(s4[2]))
    p_n, v_n, q_n, omega_n = (a + h / 6.0 * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
                              for a, d1, d2, d3, d4 in zip((p, v, q, omega), k1, k2, k3, k4))
    q_n = q_n / torch.linalg.vector_norm(q_n, dim=-1, keepdim=True)
    integ_n = integ + err * h
    return p_n, v_n, q_n, omega_n, integ_n, thrusts


def control_step(p: torch.Tensor, v: torch.Tensor, q: torch.Tensor, omega: torch.Tensor,
                 integ: torch.Tensor, action: torch.Tensor, wind_force: torch.Tensor,
                 tp: TorchQuadrotorParams):
    """One 0.02 s control step (``params.substeps`` substeps) with ``action`` [N, 4] already
    clipped and ``wind_force`` [N, 3] held; returns (p, v, q, omega, integ)."""
    for _ in range(tp.params.substeps):
        p, v, q, omega, integ, _ = substep(p, v, q, omega, integ, action, wind_force, tp)
    return p, v, q, omega, integ


def fan_air_speed(p: torch.Tensor) -> torch.Tensor:
    """:func:`adnode_ros.sim.wind_fields.fan_air_speed` in torch: air speed [N] (m/s) at
    positions ``p`` [N, 3] (m)."""
    centre = p.new_tensor(FAN_POSITION)
    e = p.new_tensor(FAN_DIRECTION)
    rel = p - centre
    s = rel @ e
    r = torch.linalg.vector_norm(rel - s[..., None] * e, dim=-1)
    s_down = torch.clamp(s, min=0.0)
    radius = FAN_RADIUS + s_down * FAN_SPREAD_TAN
    lateral = torch.exp(-FAN_LATERAL_DECAY * torch.clamp(r - radius, min=0.0) / radius)
    speed = FAN_PEAK_AIR_SPEED * torch.exp(-FAN_LONGITUDINAL_DECAY * s_down) * lateral
    return torch.where(s >= 0.0, speed, torch.zeros_like(speed))


def wind_force(field: WindField, p: torch.Tensor, step: int) -> torch.Tensor:
    """The force d [N, 3] (N, world) of ``field`` at positions ``p`` [N, 3] and control step
    ``step`` (since the reset), with the field's current random state (the fan's Brownian
    noise as it is now). The four named fields are computed in torch; any other
    :class:`WindField` through its numpy ``force`` (exact, via the host)."""
    t = step * DT
    if type(field) in (ConstantWind, SinusoidalWind):  # uniform in space
        d = field.force(np.zeros(3), t, step)
        return p.new_tensor(d).expand_as(p)
    if type(field) is FanWind:
        e = p.new_tensor(FAN_DIRECTION)
        return FAN_DRAG * fan_air_speed(p)[..., None] * e + p.new_tensor(field.noise)
    if type(field) is PiecewiseWind:
        d_x = torch.where(p[..., 0] >= PIECEWISE_BOUNDARY_X, PIECEWISE_HIGH, PIECEWISE_LOW)
        return torch.stack([d_x, torch.zeros_like(d_x), torch.zeros_like(d_x)], dim=-1)
    d = field.force(p.detach().cpu().double().numpy(), t, step)
    return torch.as_tensor(d, dtype=p.dtype, device=p.device)


StepFn = Callable[..., tuple[torch.Tensor, ...]]
_COMPILED: dict[tuple, StepFn] = {}


def compiled_control_step(tp: TorchQuadrotorParams) -> StepFn:
    """:func:`control_step` with ``tp`` bound, compiled by ``torch.compile`` (dynamic batch
    size), once per (parameters, dtype, device) and process."""
    key = (tp.params, tp.inertia.dtype, str(tp.inertia.device))
    if key not in _COMPILED:
        def bound(p, v, q, omega, integ, action, wind):
            return control_step(p, v, q, omega, integ, action, wind, tp)
        _COMPILED[key] = torch.compile(bound, dynamic=True)
    return _COMPILED[key]


class QuadrotorOracle:
    """MPPI motion model that rolls samples out through the simulator's own equations.

    It is bound to the :class:`QuadrotorSim` the episode runs on and reads, at each rollout,
    what the simulator knows but the state [p, v, q] does not carry: the body rates ω and the
    PI integral, the control-step index (for the sinusoid's update times) and the wind field
    with its current random state. The fan's Brownian noise is held at its current value over
    the horizon (its future increments have mean zero). z is ignored.

    Args:
        sim: the episode's simulator (its parameters are the oracle's).
        dtype, device: of the planner (float32 or float64).
        compile: run the control step through ``torch.compile`` (module docstring); False
            keeps eager mode (tests, the float64 equivalence check).
    """

    kind = ORACLE_KIND
    spec = SPEC

    def __init__(self, sim: QuadrotorSim, dtype: torch.dtype = torch.float32,
                 device: torch.device | str = "cpu", compile: bool = False) -> None:
        self.sim = sim
        self.compile = compile
        self.dtype = dtype
        self.device = torch.device(device)
        self.tp = TorchQuadrotorParams.build(sim.params, dtype, device)
        self.low = torch.tensor(SPEC.action_low, dtype=dtype, device=device)
        self.high = torch.tensor(SPEC.action_high, dtype=dtype, device=device)
        self._buffers: dict[tuple, torch.Tensor] = {}

    def _control_step(self, tp: TorchQuadrotorParams, *args: torch.Tensor):
        """:func:`control_step`, compiled while ``self.compile`` holds (module docstring)."""
        if self.compile:
            try:
                return compiled_control_step(tp)(*args)
            except Exception as exc:  # noqa: BLE001 - inductor / compiler failures of any kind
                warnings.warn(f"quadrotor oracle: torch.compile failed ({type(exc).__name__}: "
                              f"{exc}); planning in eager mode", RuntimeWarning, stacklevel=3)
                self.compile = False
        return control_step(*args, tp)

    def _buffer(self, n: int, h: int, dtype: torch.dtype) -> torch.Tensor:
        key = (n, h + 1, dtype)
        out = self._buffers.get(key)
        if out is None:
            out = self._buffers[key] = torch.empty((n, h + 1, SPEC.nx), dtype=dtype,
                                                   device=self.device)
        return out

    @torch.no_grad()
    def rollout(self, state: torch.Tensor, actions: torch.Tensor,
                z: torch.Tensor | None = None) -> torch.Tensor:
        """state [10] (the simulator's current state), actions [N, H, 4] -> states
        [N, H+1, 10] (row 0 = ``state``; a reused buffer)."""
        n, horizon, _ = actions.shape
        dtype = actions.dtype
        tp = self.tp if dtype == self.dtype else TorchQuadrotorParams.build(
            self.sim.params, dtype, self.device)
        out = self._buffer(n, horizon, dtype)
        x0 = torch.as_tensor(state, dtype=dtype, device=self.device)
        out[:, 0] = x0
        def batch(x: torch.Tensor | np.ndarray) -> torch.Tensor:
            t = torch.as_tensor(x, dtype=dtype, device=self.device)
            return t.expand(n, t.shape[-1]).contiguous()

        p, v, q = batch(x0[0:3]), batch(x0[3:6]), batch(x0[6:10])
        omega, integ = batch(self.sim.body_rates), batch(self.sim.rate_integral)
        step0 = self.sim.step_count
        low, high = self.low.to(dtype), self.high.to(dtype)
        for k in range(horizon):
            a = torch.clamp(actions[:, k], low, high)
            d = wind_force(self.sim.wind, p, step0 + k).contiguous()
            p, v, q, omega, integ = self._control_step(tp, p, v, q, omega, integ, a, d)
            out[:, k + 1, 0:3] = p
            out[:, k + 1, 3:6] = v
            out[:, k + 1, 6:10] = q
        return out
