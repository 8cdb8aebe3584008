"""Mass-spring-damper simulator: exactness against the ZOH solution, regimes, changing mass."""

import numpy as np
import pytest
from adnode_ros.robots.msd import DAMPING_B, DT, MASS_REGIMES, SPRING_K
from adnode_ros.sim import make_simulator
from adnode_ros.sim.msd import CHANGING_INITIAL_MASS, CHANGING_SWITCH_STEP, MassSpringDamperSim
from scipy.linalg import expm


def zoh_matrices(mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation (A_d [2, 2], B_d [2]) over DT."""
    a = np.array([[0.0, 1.0], [-SPRING_K / mass, -DAMPING_B / mass]])
    b = np.array([0.0, 1.0 / mass])
    aug = np.zeros((3, 3))
    aug[:2, :2], aug[:2, 2] = a, b
    phi = expm(aug * DT)
    return phi[:2, :2], phi[:2, 2]


@pytest.mark.parametrize("mass", [0.5, 5.0, 12.0])
def test_matches_matrix_exponential(mass):
    sim = MassSpringDamperSim(mass=mass)
    x = sim.reset(0, initial_state=np.array([0.3, -0.2]))
    a_d, b_d = zoh_matrices(mass)
    forces = 15.0 * np.sin(np.arange(100) * 0.3) + 3.0
    for f in forces:
        x_sim = sim.step(np.array([f]))
        x = a_d @ x + b_d * f
        np.testing.assert_allclose(x_sim, x, rtol=1e-9, atol=1e-9)
    assert sim.time == pytest.approx(100 * DT)


def test_force_is_clipped():
    clipped = MassSpringDamperSim().step(np.array([50.0]))
    limit = MassSpringDamperSim().step(np.array([20.0]))
    np.testing.assert_array_equal(clipped, limit)
    with pytest.raises(ValueError):
        MassSpringDamperSim().step(np.array([np.nan]))


@pytest.mark.parametrize("regime", list(MASS_REGIMES))
def test_regimes_draw_inside_their_intervals(regime):
    sim = MassSpringDamperSim(regime=regime)
    masses = []
    for seed in range(200):
        sim.reset(seed)
        masses.append(sim.env_factors()[0])
    intervals = MASS_REGIMES[regime]
    for m in masses:
        assert any(lo <= m <= hi for lo, hi in intervals), m
    for lo, hi in intervals:  # every interval gets drawn
        assert any(lo <= m <= hi for m in masses)
    sim.reset(7)
    again = sim.env_factors()[0]
    assert again == masses[7]


def test_changing_mass_switches_at_step_150():
    sim = make_simulator("msd", regime="extreme", changing=True)
    sim.reset(3)
    target = sim.target_mass
    assert target != CHANGING_INITIAL_MASS
    seen = []
    for _ in range(CHANGING_SWITCH_STEP + 5):
        seen.append(sim.env_factors()[0])
        sim.step(np.array([1.0]))
    assert seen[:CHANGING_SWITCH_STEP] == [CHANGING_INITIAL_MASS] * CHANGING_SWITCH_STEP
    assert seen[CHANGING_SWITCH_STEP:] == [target] * 5


def test_changing_mass_dynamics_follow_the_switch():
    sim = MassSpringDamperSim(mass=10.0, changing=True)
    before, after = MassSpringDamperSim(mass=CHANGING_INITIAL_MASS), MassSpringDamperSim(mass=10.0)
    for _ in range(CHANGING_SWITCH_STEP):
        sim.step(np.array([2.0]))
        before.step(np.array([2.0]))
    np.testing.assert_array_equal(sim.state, before.state)
    after.reset(0, initial_state=sim.state)
    np.testing.assert_array_equal(sim.step(np.array([2.0])), after.step(np.array([2.0])))


def test_bad_arguments():
    with pytest.raises(ValueError, match="regime"):
        MassSpringDamperSim(regime="huge")
    with pytest.raises(ValueError):
        MassSpringDamperSim(mass=0.0)
    with pytest.raises(ValueError):
        MassSpringDamperSim().reset(0, initial_state=np.array([0.0, 1.0, 2.0]))
