"""The fan blows as the paper states it by default: its Brownian noise acts along the fan's
direction only (x for the paper's fan), so a default fan applies no y or z force; the scenario
key ``noise_axes: xyz`` puts the noise on all three axes; the simulator and the scenarios apply
what the field computes."""

from __future__ import annotations

import numpy as np
import pytest
from adnode_ros.eval.scenario import ScenarioError, parse_scenario
from adnode_ros.sim.base import make_simulator
from adnode_ros.sim.wind_fields import FAN_NOISE, make_wind

STEPS = 250
DT = 0.02


def applied_winds(sim, steps: int = STEPS) -> np.ndarray:
    """The wind forces [steps, 3] (N) the quadrotor simulator applies (its env factors), at
    hover."""
    sim.reset(3)
    out = []
    for _ in range(steps):
        out.append(np.array(sim.env_factors()))
        sim.step(np.zeros(4))
    return np.array(out)


def test_a_default_fan_applies_no_y_or_z_force():
    winds = applied_winds(make_simulator("quadrotor", wind="fan", wind_x=0.0))
    assert np.all(winds[:, 1:] == 0.0)
    assert np.ptp(winds[:, 0]) > 0.0   # the jet and its noise along x


def noise_increments(fan, steps: int = 2000) -> np.ndarray:
    """The fan's noise increments [steps, 3] (N) over ``steps`` control steps of DT."""
    fan.reset(7)
    out = []
    for _ in range(steps):
        before = fan.noise.copy()
        fan.advance(DT)
        out.append(fan.noise - before)
    return np.array(out)


def test_the_default_noise_is_a_brownian_motion_along_the_fan_direction():
    for direction in ((1.0, 0.0, 0.0), (0.0, 2.0, 0.0)):
        fan = make_wind("fan", direction=list(direction)) if direction[1] else make_wind("fan")
        steps = noise_increments(fan)
        e = np.asarray(direction) / np.linalg.norm(direction)
        np.testing.assert_allclose(steps - (steps @ e)[:, None] * e, 0.0, atol=1e-15)
        assert np.std(steps @ e) == pytest.approx(FAN_NOISE * np.sqrt(DT), rel=0.05)


def test_noise_axes_xyz_blows_on_every_axis():
    steps = noise_increments(make_wind("fan", noise_axes="xyz"))
    np.testing.assert_allclose(np.std(steps, axis=0), FAN_NOISE * np.sqrt(DT), rtol=0.06)
    with pytest.raises(ValueError, match="noise_axes must be one of fan, xyz"):
        make_wind("fan", noise_axes="z")


def test_the_scenario_key_reaches_the_field():
    doc = {"robot": "quadrotor", "task": "hover", "planner": "mppi_quadrotor.yaml",
           "starts": {"generator": "cube_vertices"}, "seeds": [0],
           "wind": {"name": "fan", "noise_axes": "xyz"}}
    sc = parse_scenario(doc)
    assert sc.wind.options == {"noise_axes": "xyz"} and sc.wind_field().noise_axes == "xyz"
    doc["wind"] = {"name": "fan"}
    assert parse_scenario(doc).wind_field().noise_axes == "fan"
    doc["wind"] = {"name": "fan", "noise_axes": "sideways"}
    with pytest.raises(ScenarioError, match="noise_axes"):
        parse_scenario(doc)
