"""ROS-free quadrotor simulator (paper appendix / DATT rigid body) with a 500 Hz body-rate loop.

Dynamics (world frame, z up, g = [0, 0, −9.81] m/s²; body rates ω in the body frame):

    ṗ = v,   m v̇ = m g + R e₃ f_Σ + d,   q̇ = ½ q ⊗ [0, ω]  (Ṙ = R S(ω)),   J ω̇ = Jω × ω + τ.

Each 0.02 s control step runs ``params.substeps`` (10) substeps of h = 2 ms. In every substep:

1. PI body-rate loop: e = ω_des − ω, τ_cmd = J ⊙ (k_p ⊙ e + k_i ⊙ ∫e) (k_p in 1/s, k_i in 1/s²,
   per body axis), thrust command f_cmd = u_f + m·g;
2. mixer: [f_cmd; τ_cmd] → four motor thrusts (X layout), each clipped to [motor_min, motor_max],
   mapped back to the [f_Σ; τ] actually applied, so saturation is real;
3. RK4 of (p, v, q, ω) over h with f_Σ, τ and the wind d held; q renormalised; the integral ∫e
   advanced by forward Euler, e·h.

The wind force d is evaluated once per control step at its starting state and held over it.
The math is in pure, broadcasting numpy functions (vectors on the last axis) so that it ports
to batched torch one to one; :class:`QuadrotorSim` wraps them behind the Simulator interface.
"""

from __future__ import annotations

import numpy as np

from adnode_ros.robots.quadrotor import DT, GRAVITY, SPEC, QuadrotorParams
from adnode_ros.sim.wind_fields import ConstantWind, WindField, make_wind

DEFAULT_PARAMS = QuadrotorParams()
GRAVITY_VEC = np.array([0.0, 0.0, -GRAVITY])  # m/s², world frame
#: Yaw-torque sign of each motor (alternating spin directions), motor order as in
#: :func:`motor_positions`.
MOTOR_YAW_SIGNS = np.array([1.0, 1.0, -1.0, -1.0])


def motor_positions(params: QuadrotorParams) -> np.ndarray:
    """Motor positions [4, 2] (m, body x forward / y left) of the X layout: front-right,
    back-left, front-left, back-right, each ``params.arm`` from the centre."""
    half = params.arm / np.sqrt(2.0)
    return np.array([[half, -half], [-half, half], [half, half], [-half, -half]])


def mixer_matrix(params: QuadrotorParams) -> np.ndarray:
    """Matrix M [4, 4] with [f_Σ, τ_x, τ_y, τ_z] = M @ motor thrusts [4] (N, N·m).

    τ_x = Σ y_i f_i, τ_y = −Σ x_i f_i, τ_z = c Σ s_i f_i (c = ``params.yaw_coeff`` m,
    s_i = ``MOTOR_YAW_SIGNS``).
    """
    pos = motor_positions(params)
    return np.stack([np.ones(4), pos[:, 1], -pos[:, 0], params.yaw_coeff * MOTOR_YAW_SIGNS])


def motors_from_wrench(wrench: np.ndarray, params: QuadrotorParams) -> np.ndarray:
    """Motor thrusts [..., 4] (N) for a wrench [..., 4] = [f_Σ, τ] (N, N·m), each clipped to
    [motor_min, motor_max]."""
    raw = wrench @ np.linalg.inv(mixer_matrix(params)).T
    return np.clip(raw, params.motor_min, params.motor_max)


def wrench_from_motors(thrusts: np.ndarray, params: QuadrotorParams) -> np.ndarray:
    """The wrench [..., 4] = [f_Σ, τ_x, τ_y, τ_z] (N, N·m) of motor thrusts [..., 4] (N)."""
    return thrusts @ mixer_matrix(params).T


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b of quaternions [..., 4] ([w, x, y, z])."""
    aw, av = a[..., :1], a[..., 1:]
    bw, bv = b[..., :1], b[..., 1:]
    w = aw * bw - np.sum(av * bv, axis=-1, keepdims=True)
    v = aw * bv + bw * av + np.cross(av, bv)
    return np.concatenate([w, v], axis=-1)


def body_z_axis(q: np.ndarray) -> np.ndarray:
    """R e₃ [..., 3]: the body z axis in the world frame for unit quaternions q [..., 4]."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([2.0 * (x * z + w * y), 2.0 * (y * z - w * x),
                     1.0 - 2.0 * (x * x + y * y)], axis=-1)


def rate_controller(omega: np.ndarray, integ: np.ndarray, omega_des: np.ndarray,
                    params: QuadrotorParams) -> np.ndarray:
    """PI body-rate torque command τ = J ⊙ (k_p ⊙ e + k_i ⊙ ∫e) [..., 3] (N·m), e = ω_des − ω
    (rad/s), ``integ`` = ∫e (rad) [..., 3]."""
    inertia = np.asarray(params.inertia)
    err = omega_des - omega
    return inertia * (np.asarray(params.kp_rate) * err + np.asarray(params.ki_rate) * integ)


def rigid_body_derivative(v: np.ndarray, q: np.ndarray, omega: np.ndarray,
                          thrust: np.ndarray, torque: np.ndarray, wind_force: np.ndarray,
                          params: QuadrotorParams):
    """(ṗ, v̇, q̇, ω̇) for v [..., 3], q [..., 4], ω [..., 3], thrust f_Σ [...] (N), torque τ
    [..., 3] (N·m, body) and wind force d [..., 3] (N, world)."""
    inertia = np.asarray(params.inertia)
    acc = GRAVITY_VEC + (body_z_axis(q) * thrust[..., None] + wind_force) / params.mass
    q_dot = 0.5 * quat_multiply(q, np.concatenate([np.zeros_like(omega[..., :1]), omega],
                                                  axis=-1))
    omega_dot = (torque - np.cross(omega, inertia * omega)) / inertia
    return v, acc, q_dot, omega_dot


def substep(p: np.ndarray, v: np.ndarray, q: np.ndarray, omega: np.ndarray, integ: np.ndarray,
            action: np.ndarray, wind_force: np.ndarray, params: QuadrotorParams):
    """One 500 Hz substep (h = DT / params.substeps) of the rate loop, mixer and rigid body.

    Args: p, v [..., 3] (m, m/s, world); q [..., 4] ([w, x, y, z]); omega [..., 3] (rad/s, body);
    integ [..., 3] (rad, PI integral); action [..., 4] = [u_f (N), ω_des (rad/s)], already
    clipped; wind_force [..., 3] (N, world).
    Returns: (p, v, q, omega, integ, motor thrusts [..., 4] (N)) after the substep.
    """
    h = DT / params.substeps
    omega_des = action[..., 1:]
    tau_cmd = rate_controller(omega, integ, omega_des, params)
    f_cmd = action[..., :1] + params.mass * GRAVITY
    thrusts = motors_from_wrench(np.concatenate([f_cmd, tau_cmd], axis=-1), params)
    wrench = wrench_from_motors(thrusts, params)
    f_total, tau = wrench[..., 0], wrench[..., 1:]

    def deriv(x):
        return rigid_body_derivative(x[1], x[2], x[3], f_total, tau, wind_force, params)

    x0 = (p, v, q, omega)
    k1 = deriv(x0)
    k2 = deriv(tuple(a + 0.5 * h * k for a, k in zip(x0, k1)))
    k3 = deriv(tuple(a + 0.5 * h * k for a, k in zip(x0, k2)))
    k4 = deriv(tuple(a + h * k for a, k in zip(x0, k3)))
    p_n, v_n, q_n, omega_n = (a + h / 6.0 * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
                              for a, d1, d2, d3, d4 in zip(x0, k1, k2, k3, k4))
    q_n = q_n / np.linalg.norm(q_n, axis=-1, keepdims=True)
    integ_n = integ + (omega_des - omega) * h
    return p_n, v_n, q_n, omega_n, integ_n, thrusts


class QuadrotorSim:
    """Quadrotor behind the Simulator interface: state [p (3), v (3), q (4)], action
    [u_f, ω_r, ω_p, ω_y], dt = 0.02 s; ``env_factors()`` = wind force [3] (N, world).

    Args:
        wind: a field name for :func:`make_wind` or a :class:`WindField`.
        wind_x: d_x (N) of the ``constant`` field (None draws U[−1, 1] per reset seed); only
            with ``wind="constant"``.
        params: physical and rate-loop parameters.
        seed: seed of the first reset.

    The body rates ω and the PI integral are internal (not in the state); ``reset`` zeros them.
    ``body_rates`` is ω after the last substep, ``substep_body_rates`` [substeps, 3] the 500 Hz
    trace of the last control step, ``motor_thrusts`` [4] (N) the last substep's motors,
    ``rate_integral`` [3] the PI integral and ``step_count`` the control steps since the reset
    (what the oracle in :mod:`adnode_ros.sim.quadrotor_torch` reads).
    """

    spec = SPEC
    dt = DT

    def __init__(self, wind: str | WindField = "constant", wind_x: float | None = 0.0,
                 params: QuadrotorParams = DEFAULT_PARAMS, seed: int = 0) -> None:
        if isinstance(wind, WindField):
            if wind_x != 0.0:
                raise ValueError("wind_x applies to wind='constant' only, not to a wind object")
            self.wind = wind
        elif wind == "constant":
            self.wind = ConstantWind(wind_x)
        else:
            if wind_x != 0.0:
                raise ValueError(f"wind_x applies to wind='constant' only, not {wind!r}")
            self.wind = make_wind(wind)
        self.params = params
        self.reset(seed)

    @property
    def state(self) -> np.ndarray:
        return np.concatenate([self._p, self._v, self._q])

    @property
    def time(self) -> float:
        return self._step * self.dt

    @property
    def body_rates(self) -> np.ndarray:
        return self._omega.copy()

    @property
    def substep_body_rates(self) -> np.ndarray:
        return self._rate_trace.copy()

    @property
    def motor_thrusts(self) -> np.ndarray:
        return self._thrusts.copy()

    @property
    def rate_integral(self) -> np.ndarray:
        """The PI loop's integral ∫e [3] (rad) after the last substep."""
        return self._integ.copy()

    @property
    def step_count(self) -> int:
        """Control steps since the last reset (the wind fields' ``step``)."""
        return self._step

    def reset(self, seed: int, initial_state: np.ndarray | None = None) -> np.ndarray:
        """Start an episode at ``initial_state`` [10] (default: level, at rest at the origin)."""
        if initial_state is None:
            initial_state = np.array([0.0] * 6 + [1.0, 0.0, 0.0, 0.0])
        s = np.asarray(initial_state, dtype=float)
        if s.shape != (self.spec.nx,) or not np.all(np.isfinite(s)):
            raise ValueError(f"quadrotor: initial_state must be {self.spec.nx} finite values, "
                             f"got {s.tolist()}")
        norm = np.linalg.norm(s[6:10])
        if norm == 0.0:
            raise ValueError("quadrotor: initial quaternion is zero")
        self._p, self._v, self._q = s[0:3].copy(), s[3:6].copy(), s[6:10] / norm
        self._omega = np.zeros(3)
        self._integ = np.zeros(3)
        self._rate_trace = np.zeros((self.params.substeps, 3))
        self._thrusts = np.full(4, self.params.mass * GRAVITY / 4.0)
        self._step = 0
        self.wind.reset(seed)
        return self.state

    def env_factors(self) -> np.ndarray:
        """The wind force [wind_x, wind_y, wind_z] (N, world) at the current state and time."""
        return self.wind.force(self._p, self.time, self._step)

    def step(self, action: np.ndarray) -> np.ndarray:
        """Advance one control step with ``action`` [4] (clipped); returns the state [10]."""
        a = self.spec.clip_action(action)
        d = self.env_factors()
        p, v, q, omega, integ = self._p, self._v, self._q, self._omega, self._integ
        for i in range(self.params.substeps):
            p, v, q, omega, integ, self._thrusts = substep(p, v, q, omega, integ, a, d,
                                                           self.params)
            self._rate_trace[i] = omega
        self._p, self._v, self._q, self._omega, self._integ = p, v, q, omega, integ
        self.wind.advance(self.dt)
        self._step += 1
        return self.state
