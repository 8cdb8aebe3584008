"""random_driver's core: random actions that keep the Sphero stand-in on the table for a
2-minute (sim time) run, the boundary rule's return action, episodes and repeated stamps; and
texture_labeler's core."""

from __future__ import annotations

import math

import numpy as np
import pytest
from adnode_ros.collect.random_driver import RandomDriver, RandomDriverSettings
from adnode_ros.collect.sphero import COLLECT_NOISE_SIGMA
from adnode_ros.perception.texture_labeler import TextureLabeler, TextureLabelerSettings
from adnode_ros.robots.sphero import DT, state_from_pose_velocity
from adnode_ros.settings import SettingsError, from_mapping
from adnode_ros.sim.sphero import SpheroSim

#: The stand-in's chassis reaches 0.1 m ahead of its centre: the centre must stay this far in.
BODY_HALF_LENGTH_M = 0.1
TWO_MINUTES = round(120.0 / DT)   # 1800 control steps


def drive(layout: str, settings: RandomDriverSettings, steps: int, seed: int):
    """Run the stand-in under the driver; returns (min distance of the centre to an edge m,
    the step it first came within BODY_HALF_LENGTH_M of an edge or None, the driver, actions)."""
    sim = SpheroSim(layout, random_start=True)
    state = sim.reset(seed)
    driver = RandomDriver(settings)
    table = sim.layout.table
    closest, left_at, actions = math.inf, None, []
    for k in range(steps):
        step = driver.act(round(k * 4 * 1e9 / 60), state)
        actions.append(step.action)
        state = sim.step(step.action)
        x, y = state[:2]
        edge = min(x - table.x_min, table.x_max - x, y - table.y_min, table.y_max - y)
        closest = min(closest, edge)
        if left_at is None and edge < BODY_HALF_LENGTH_M:
            left_at = k
    assert sim.time == pytest.approx(steps * DT)
    return closest, left_at, driver, np.array(actions)


@pytest.mark.parametrize("layout, mode, seed, sigma", [
    ("layout1", "uniform", 0, None), ("all_paper", "nominal_noise", 1, None),
    ("bare_table", "nominal_noise", 2, COLLECT_NOISE_SIGMA)])   # what `adnode collect` draws
def test_random_actions_never_leave_the_table_in_two_minutes(layout, mode, seed, sigma):
    settings = RandomDriverSettings(mode=mode, seed=seed, layout=layout,
                                    **({"noise_sigma": sigma} if sigma else {}))
    closest, left_at, driver, actions = drive(layout, settings, TWO_MINUTES, seed)
    assert left_at is None, f"the robot reached the table edge at step {left_at}"
    assert closest > BODY_HALF_LENGTH_M
    # the rule had work to do, and most steps stayed random
    assert 0.05 < driver.return_steps / TWO_MINUTES < 0.5
    assert np.all(np.abs(actions[:, 1]) <= math.pi / 4 + 1e-12)
    assert np.all(np.abs(actions[:, 0]) <= 1.0)


def test_without_the_rule_the_same_actions_drive_off_the_table():
    # margin 0 and no look-ahead: the rule acts only once the robot is already off the table
    settings = RandomDriverSettings(seed=0, layout="layout1", margin_m=0.0, lookahead_s=0.0,
                                    release_m=0.0)
    _, left_at, _, _ = drive("layout1", settings, TWO_MINUTES, 0)
    assert left_at is not None and left_at < TWO_MINUTES


def test_uniform_actions_span_the_bounds_and_are_held():
    driver = RandomDriver(RandomDriverSettings(hold_steps=4, seed=3))
    centre = state_from_pose_velocity(0.0, 0.0, 0.0, 0.0, 0.0)
    acts = np.array([driver.act(k * 66_666_667, centre).action for k in range(400)])
    assert np.all(acts[::4] == acts[1::4]) and np.all(acts[::4] == acts[3::4])
    assert np.any(acts[4] != acts[3])
    draws = acts[::4]
    assert draws[:, 0].min() < -0.9 and draws[:, 0].max() > 0.9
    assert draws[:, 1].min() < -0.7 and draws[:, 1].max() > 0.7
    assert driver.return_steps == 0


def test_nominal_noise_draws_have_the_set_mean_and_spread():
    driver = RandomDriver(RandomDriverSettings(mode="nominal_noise", nominal=(0.2, 0.0),
                                               noise_sigma=(0.1, 0.05), seed=0))
    draws = np.array([driver.draw() for _ in range(4000)])
    np.testing.assert_allclose(draws.mean(axis=0), [0.2, 0.0], atol=0.01)
    np.testing.assert_allclose(draws.std(axis=0), [0.1, 0.05], rtol=0.05)


def test_near_an_edge_the_rule_brakes_turns_toward_the_centre_then_drives():
    driver = RandomDriver(RandomDriverSettings(seed=0))
    # at rest facing +x at the origin
    assert not driver.act(0, state_from_pose_velocity(0.0, 0.0, 0.0, 0.0, 0.0)).returning
    # heading for the +x edge at 0.8 m/s: look-ahead 1.3 m is past the 0.3 m margin (x ≤ 0.97)
    step = driver.act(66_666_667, state_from_pose_velocity(0.9, 0.0, 0.0, 0.8, 0.0))
    assert step.returning and step.action[0] == 0.0          # brake: no forward command
    assert abs(step.action[1]) == pytest.approx(math.pi / 4)  # the centre is behind: full turn
    # nearly facing the centre: drive back slowly, steering by the remaining heading error
    # (u_turn is relative to the measured heading)
    step = driver.act(133_333_333, state_from_pose_velocity(1.05, 0.1, math.pi - 0.2, 0, 0))
    assert step.returning and step.action[0] == pytest.approx(0.3)
    assert step.action[1] == pytest.approx(
        math.remainder(math.atan2(-0.1, -1.05) - (math.pi - 0.2), 2 * math.pi), abs=1e-9)
    # it lets go only margin + release (0.4 m) inside the edges
    assert driver.act(200_000_000, state_from_pose_velocity(0.9, 0.0, math.pi, 0, 0)).returning
    assert not driver.act(266_666_667,
                          state_from_pose_velocity(0.8, 0.0, math.pi, 0, 0)).returning


def test_repeated_stamps_are_not_answered_and_a_gap_starts_an_episode():
    driver = RandomDriver(RandomDriverSettings(seed=0))
    s = state_from_pose_velocity(0.0, 0.0, 1.0, 0.0, 0.0)
    first = driver.act(0, s)
    assert first is not None and driver.act(0, s) is None
    second = driver.act(66_666_667, s)
    assert np.array_equal(second.action, first.action)   # held (hold_steps 5)
    gap = 66_666_667 + 4 * 66_666_667   # > 3·dt: a new episode: a fresh draw
    third = driver.act(gap, state_from_pose_velocity(0.0, 0.0, -2.0, 0.0, 0.0))
    assert driver.episodes.episodes == 2
    assert not np.array_equal(third.action, first.action)


@pytest.mark.parametrize("params, match", [
    ({"mode": "gaussian"}, "mode must be one of"),
    ({"noise_sigma": [0.1]}, "noise_sigma needs 2 values"),
    ({"hold_steps": 0}, "hold_steps must be >= 1"),
    ({"margin_m": 0.5, "release_m": 0.2}, "leaves no room"),
    ({"layout": "no_such_layout"}, "cannot read layout file"),
])
def test_bad_driver_settings_say_what_is_wrong(params, match):
    with pytest.raises(SettingsError, match=match):
        from_mapping(RandomDriverSettings, params, source="random_driver.yaml")


def test_texture_labeler_gives_the_assigned_coefficient_under_the_robot():
    labeler = TextureLabeler(TextureLabelerSettings(layout="layout1"))
    assert labeler.labels == ("friction",)
    for (x, y), tex, mu, on in (((-1.0, 0.0), "table", 0.5, True),
                                ((0.0, 0.0), "paper", 0.2, True),
                                ((0.5, 0.5), "paper", 0.2, True),
                                ((2.0, 0.0), "table", 0.5, False)):
        label = labeler.label(x, y)
        assert (label.texture, label.env_factors.tolist(), label.on_table) == (tex, [mu], on)
    with pytest.raises(ValueError, match="finite"):
        labeler.label(float("nan"), 0.0)
    with pytest.raises(SettingsError, match="cannot read layout file"):
        from_mapping(TextureLabelerSettings, {"layout": "nowhere.yaml"}, source="x.yaml")


def test_texture_labels_never_go_back_in_time():
    labeler = TextureLabeler(TextureLabelerSettings(layout="layout1"))
    assert labeler.label_stamped(100, 0.0, 0.0).env_factors.tolist() == [0.2]
    assert labeler.label_stamped(200, -1.0, 0.0).env_factors.tolist() == [0.5]
    assert labeler.label_stamped(150, 0.0, 0.0) is None        # a re-published earlier frame
    assert labeler.label_stamped(200, -1.0, 0.0) is not None   # the newest again: a repeat
