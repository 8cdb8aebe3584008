"""Friction fields: interpolation, radial, time-varying redraws, piecewise layouts, factory."""

import numpy as np
import pytest
from adnode_ros.robots.diffdrive import NON_SLIPPERY, SLIPPERY
from adnode_ros.sim.friction_fields import FrictionField, friction_from_t, make_field


def test_interpolation_between_the_paper_sets():
    np.testing.assert_allclose(friction_from_t(0.0), NON_SLIPPERY)
    np.testing.assert_allclose(friction_from_t(1.0), SLIPPERY)
    # halfway: [(2 + 0.7)/2, (0.005 + 0.04)/2, 0.005]
    np.testing.assert_allclose(friction_from_t(0.5), [1.35, 0.0225, 0.005])
    np.testing.assert_allclose(friction_from_t(np.array([-1.0, 2.0])),
                               [NON_SLIPPERY, SLIPPERY])


def test_uniform_fields_by_value_and_name():
    assert make_field("slippery").t_at([0.3, -0.2], 7) == 1.0
    assert make_field("non_slippery").t_at([0.3, -0.2], 7) == 0.0
    field = make_field("uniform", t=0.25)
    np.testing.assert_allclose(field.friction_at([0.9, 0.9], 0), friction_from_t(0.25))
    assert field.t_at(np.zeros((4, 3, 2)), 0).shape == (4, 3)
    with pytest.raises(ValueError, match="t must lie"):
        make_field("uniform", t=1.5)


def test_radial_field():
    field = make_field("radial")
    assert field.t_at([0.0, 0.0], 0) == 0.0
    assert field.t_at([0.3, 0.4], 0) == pytest.approx(0.5)     # r = 0.5 m
    assert field.t_at([0.0, -0.5], 99) == pytest.approx(0.5)   # the same at any step
    assert field.t_at([1.0, 0.0], 0) == 1.0
    assert field.t_at([0.9, 0.9], 0) == 1.0                     # r = 1.27 m saturates
    np.testing.assert_allclose(field.friction_at([0.6, 0.8], 0), SLIPPERY)


@pytest.mark.parametrize("period", [5, 10, 20])
def test_time_varying_redraws_every_period(period):
    field = make_field("time_varying", period_steps=period, seed=3)
    t = np.array([field.t_at([0.0, 0.0], k) for k in range(4 * period)])
    blocks = t.reshape(4, period)
    assert np.all(blocks == blocks[:, :1])                   # constant within a block
    assert np.all(np.diff(blocks[:, 0]) != 0.0)              # redrawn at each block start
    assert np.all((t >= 0.0) & (t <= 1.0))
    # the same everywhere in the arena
    assert np.all(field.t_at(np.array([[0.9, -0.9], [-0.4, 0.2]]), 2 * period) == blocks[2, 0])
    # same seed repeats, in any lookup order; another seed differs
    again = make_field("time_varying", period_steps=period, seed=3)
    assert again.t_at([0, 0], 3 * period) == blocks[3, 0]
    assert again.t_at([0, 0], 0) == blocks[0, 0]
    field.reset(4)
    assert field.t_at([0, 0], 0) != blocks[0, 0]


def test_time_varying_rejects_other_periods():
    with pytest.raises(ValueError, match="period_steps"):
        make_field("time_varying", period_steps=7)


def test_piecewise_layout_regions():
    quad = make_field("quadrants")
    assert [quad.t_at(p, 0) for p in ([0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5], [0.5, -0.5])] \
        == [1.0, 0.0, 1.0, 0.0]
    stripes = make_field("stripes")
    assert [stripes.t_at([x, y], 0) for x, y in ([-0.75, 0.9], [-0.25, -0.9], [0.25, 0.0],
                                                 [0.75, 0.3])] == [0.0, 1.0, 0.0, 1.0]
    checker = make_field("checkerboard")
    assert checker.t_at([-0.9, -0.9], 0) == 0.0             # corner square is N
    assert checker.t_at([-0.4, -0.9], 0) == 1.0
    assert checker.t_at([-0.4, -0.4], 0) == 0.0
    assert checker.t_at([0.25, 0.25], 0) == 0.0              # (2 + 2) even
    assert checker.t_at([0.25, -0.25], 0) == 1.0             # (2 + 1) odd
    # every layout has both frictions, in about equal shares over the arena
    g = np.linspace(-0.99, 0.99, 100)
    grid = np.stack(np.meshgrid(g, g), axis=-1)
    for field in (quad, stripes, checker):
        assert isinstance(field, FrictionField)
        assert np.mean(field.t_at(grid, 0)) == pytest.approx(0.5, abs=0.02)


def test_unknown_names_are_clear_errors():
    with pytest.raises(ValueError, match="unknown friction field 'ice'.*radial"):
        make_field("ice")


def test_switching_field_changes_once_at_its_step():
    from adnode_ros.sim.friction_fields import make_field

    f = make_field("switch", t_before=0.0, t_after=1.0, switch_step=15)
    assert [f.t_at(np.zeros(2), k) for k in (0, 14, 15, 40)] == [0.0, 0.0, 1.0, 1.0]
    np.testing.assert_allclose(f.friction_at(np.zeros(2), 15), [0.7, 0.04, 0.01])
