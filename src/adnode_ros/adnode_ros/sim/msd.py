"""ROS-free mass-spring-damper simulator: ẋ = A x + B u, A = [[0, 1], [−k/m, −b/m]],
B = [0, 1/m], state [x (m), ẋ (m/s)], u = F (N) held over each 0.05 s control step and
integrated with RK4 substeps; ``env_factors()`` = [mass (kg)]."""

from __future__ import annotations

import numpy as np

from adnode_ros.robots.msd import DAMPING_B, DT, MASS_REGIMES, SPEC, SPRING_K

SUBSTEPS = 20  # RK4 substeps per control step
CHANGING_INITIAL_MASS = 5.0  # kg, mass before the switch in changing-mass mode
CHANGING_SWITCH_STEP = 150  # control steps with the initial mass before the switch


def draw_regime_mass(regime: str, rng: np.random.Generator) -> float:
    """A mass (kg) uniform over the union of the regime's intervals (``MASS_REGIMES``)."""
    if regime not in MASS_REGIMES:
        raise ValueError(f"unknown mass regime {regime!r}; choose one of "
                         f"{', '.join(MASS_REGIMES)}")
    intervals = np.asarray(MASS_REGIMES[regime])
    lengths = intervals[:, 1] - intervals[:, 0]
    low, high = intervals[rng.choice(len(intervals), p=lengths / lengths.sum())]
    return float(rng.uniform(low, high))


def msd_derivative(state: np.ndarray, force: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """ẋ [..., 2] for state [..., 2], force [...] (N) and mass [...] (kg)."""
    x, v = state[..., 0], state[..., 1]
    acc = (force - SPRING_K * x - DAMPING_B * v) / mass
    return np.stack([v, acc], axis=-1)


def msd_step(state: np.ndarray, force: np.ndarray, mass: np.ndarray, dt: float = DT,
             substeps: int = SUBSTEPS) -> np.ndarray:
    """State [..., 2] after ``dt`` s with ``force`` [...] held, by ``substeps`` RK4 steps."""
    h = dt / substeps
    s = state
    for _ in range(substeps):
        k1 = msd_derivative(s, force, mass)
        k2 = msd_derivative(s + 0.5 * h * k1, force, mass)
        k3 = msd_derivative(s + 0.5 * h * k2, force, mass)
        k4 = msd_derivative(s + h * k3, force, mass)
        s = s + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return s


class MassSpringDamperSim:
    """Mass-spring-damper behind the Simulator interface.

    Args:
        mass: fixed mass (kg), used when ``regime`` is None.
        regime: ``standard``, ``moderate`` or ``extreme``: each reset draws the mass from the
            regime's intervals with the reset's seed.
        changing: start at 5 kg and switch to the fixed or drawn mass after 150 control steps.
        seed: seed of the first reset.
    """

    spec = SPEC
    dt = DT

    def __init__(self, mass: float = 5.0, regime: str | None = None, changing: bool = False,
                 seed: int = 0) -> None:
        if regime is not None and regime not in MASS_REGIMES:
            raise ValueError(f"unknown mass regime {regime!r}; choose one of "
                             f"{', '.join(MASS_REGIMES)}")
        if mass <= 0.0:
            raise ValueError(f"mass must be positive, got {mass}")
        self.fixed_mass = float(mass)
        self.regime = regime
        self.changing = changing
        self.reset(seed)

    @property
    def state(self) -> np.ndarray:
        return self._state.copy()

    @property
    def time(self) -> float:
        return self._step * self.dt

    @property
    def mass(self) -> float:
        """The mass (kg) the next step uses."""
        if self.changing and self._step < CHANGING_SWITCH_STEP:
            return CHANGING_INITIAL_MASS
        return self.target_mass

    def reset(self, seed: int, initial_state: np.ndarray | None = None) -> np.ndarray:
        """Start an episode at ``initial_state`` [2] (default at rest at x = 0)."""
        s = np.zeros(2) if initial_state is None else np.asarray(initial_state, dtype=float)
        if s.shape != (2,) or not np.all(np.isfinite(s)):
            raise ValueError(f"msd: initial_state must be 2 finite values, got {s.tolist()}")
        if self.regime is None:
            self.target_mass = self.fixed_mass
        else:
            self.target_mass = draw_regime_mass(self.regime, np.random.default_rng(seed))
        self._state = s.copy()
        self._step = 0
        return self.state

    def env_factors(self) -> np.ndarray:
        """[mass] (kg) at the current step."""
        return np.array([self.mass])

    def step(self, action: np.ndarray) -> np.ndarray:
        """Advance one control step with force ``action`` [1] (N, clipped to ±20)."""
        force = self.spec.clip_action(action)[0]
        self._state = msd_step(self._state, force, self.mass)
        self._step += 1
        return self.state
