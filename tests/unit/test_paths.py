"""Reference paths: stadium geometry, closest points, point/heading at arc length, lap progress,
the quadrotor circle."""

import math

import numpy as np
import pytest
from adnode_ros.control.paths import (
    SPHERO_CIRCLE_RADIUS,
    CircleReference,
    HoverReference,
    LapProgress,
    PolylinePath,
    circle_path,
    sphero_circle_path,
    stadium_path,
    stadium_point,
    waypoint_path,
)

PI = math.pi
L_STADIUM = 2.0 + 0.8 * PI  # two 1 m straights + a 0.4 m circle
QUARTER_ARC = 0.4 * PI / 2  # a quarter of the r = 0.4 m circle


@pytest.fixture(scope="module")
def stadium():
    return stadium_path()


def test_stadium_length_and_start(stadium):
    assert L_STADIUM == pytest.approx(4.5133, abs=1e-4)
    assert stadium.closed
    assert stadium.length == pytest.approx(L_STADIUM, abs=1e-4)  # chords: < 20 µm short
    np.testing.assert_allclose(stadium.points[0], [0.0, -0.4])


@pytest.mark.parametrize("xy, s, dist", [
    ((0.0, -0.5), 0.0, 0.1),  # below the start
    ((0.3, -0.4), 0.3, 0.0),  # on the bottom straight
    ((0.9, 0.0), 0.5 + QUARTER_ARC, 0.0),  # rightmost point of the right semicircle
    ((1.0, 0.0), 0.5 + QUARTER_ARC, 0.1),  # outside it
    ((-0.5, 0.4), 1.5 + 0.4 * PI, 0.0),  # end of the top straight
    ((-0.9, 0.0), 1.5 + 0.4 * PI + QUARTER_ARC, 0.0),  # leftmost point
])
def test_stadium_closest_point(stadium, xy, s, dist):
    got_s, got_d = stadium.closest(np.array(xy))
    # off the path, a chord maps arc length with an error below dist / radius · spacing / 2
    assert got_s == pytest.approx(s, abs=1e-4 + dist / 0.4 * 0.0025)
    assert got_d == pytest.approx(dist, abs=1e-4)


def test_closest_is_batched(stadium):
    pts = np.array([[[0.0, -0.5], [0.9, 0.0]], [[0.3, -0.4], [-0.9, 0.0]]])
    s, d = stadium.closest(pts)
    assert s.shape == d.shape == (2, 2)
    np.testing.assert_allclose(s, [[0.0, 0.5 + QUARTER_ARC],
                                   [0.3, 1.5 + 0.4 * PI + QUARTER_ARC]], atol=1e-4)


def test_point_and_heading_at_arc_length(stadium):
    s = np.array([0.2, 0.5 + QUARTER_ARC, L_STADIUM / 2, 1.5 + 0.4 * PI + QUARTER_ARC,
                  L_STADIUM + 0.2])
    np.testing.assert_allclose(stadium.point_at(s), [[0.2, -0.4], [0.9, 0.0], [0.0, 0.4],
                                                     [-0.9, 0.0], [0.2, -0.4]], atol=1e-4)
    heading = stadium.heading_at(s)
    expected = np.array([0.0, PI / 2, PI, -PI / 2, 0.0])
    np.testing.assert_allclose(np.cos(heading), np.cos(expected), atol=1e-2)
    np.testing.assert_allclose(np.sin(heading), np.sin(expected), atol=1e-2)


def test_stadium_point_is_the_exact_curve():
    s = np.linspace(0.0, L_STADIUM, 97)
    p = stadium_point(s)
    on_straight = np.abs(p[:, 0]) <= 0.5
    r_right = np.hypot(p[:, 0] - 0.5, p[:, 1])
    r_left = np.hypot(p[:, 0] + 0.5, p[:, 1])
    np.testing.assert_allclose(np.abs(p[on_straight, 1]), 0.4, atol=1e-12)
    np.testing.assert_allclose(r_right[p[:, 0] > 0.5], 0.4, atol=1e-12)
    np.testing.assert_allclose(r_left[p[:, 0] < -0.5], 0.4, atol=1e-12)
    # counter-clockwise: the signed area of the loop is positive
    assert 0.5 * np.sum(p[:-1, 0] * p[1:, 1] - p[1:, 0] * p[:-1, 1]) > 0


def test_open_waypoint_path_clamps():
    path = waypoint_path([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)])
    assert not path.closed and path.length == pytest.approx(2.0)
    np.testing.assert_allclose(path.point_at(np.array([-1.0, 1.5, 5.0])),
                               [[0.0, 0.0], [1.0, 0.5], [1.0, 1.0]])
    s, d = path.closest(np.array([2.0, 2.0]))
    assert (s, d) == pytest.approx((2.0, math.sqrt(2.0)))


def test_bad_paths():
    with pytest.raises(ValueError, match="at least 2"):
        PolylinePath([(0.0, 0.0)], closed=False)
    with pytest.raises(ValueError, match="repeat"):
        PolylinePath([(0.0, 0.0), (0.0, 0.0), (1.0, 0.0)], closed=False)


def test_lap_progress_wraps_around(stadium):
    start_s = L_STADIUM - 0.1
    lap = LapProgress(stadium, stadium_point(start_s))
    for s in start_s + np.arange(1, 51) * 0.05:  # 2.5 m forward, across s = 0
        lap.update(stadium_point(s))
    assert lap.progress == pytest.approx(2.5, abs=1e-3) and not lap.complete
    for s in start_s + 2.5 + np.arange(1, 45) * 0.05:
        lap.update(stadium_point(s))
    assert lap.progress == pytest.approx(4.7, abs=1e-3) and lap.complete


def test_lap_progress_backwards_is_negative(stadium):
    lap = LapProgress(stadium, (0.0, -0.4))
    for s in -np.arange(1, 11) * 0.05:
        lap.update(stadium_point(s))
    assert lap.progress == pytest.approx(-0.5, abs=1e-3)


def test_lap_progress_on_an_open_path():
    path = waypoint_path([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)])
    lap = LapProgress(path, (0.5, 0.1))
    assert lap.target == pytest.approx(1.5)
    lap.update((1.0, 0.5))
    assert lap.progress == pytest.approx(1.0) and not lap.complete
    lap.update((1.0, 1.2))
    assert lap.complete


def test_circle_and_hover_references():
    circle = CircleReference()
    np.testing.assert_allclose(circle.position(np.array([0.0, 1.25, 2.5, 5.0])),
                               [[0.5, 0, 0], [0, 0.5, 0], [-0.5, 0, 0], [0.5, 0, 0]],
                               atol=1e-12)
    hover = HoverReference((0.2, -0.2, 0.2))
    assert hover.position(np.zeros(4)).shape == (4, 3)
    with pytest.raises(ValueError):
        HoverReference((0.0, 0.0))


def test_sphero_circle_starts_at_its_top_heading_minus_x_counter_clockwise():
    path = sphero_circle_path()
    r = SPHERO_CIRCLE_RADIUS
    np.testing.assert_allclose(path.point_at(np.array(0.0)), [0.0, r], atol=1e-12)
    assert np.cos(path.heading_at(np.array(1e-4))) == pytest.approx(-1.0, abs=1e-3)  # −x
    # a quarter lap later: the left-most point, heading −y (counter-clockwise)
    np.testing.assert_allclose(path.point_at(np.array(path.length / 4)), [-r, 0.0], atol=1e-4)
    assert path.length == pytest.approx(2 * np.pi * r, rel=1e-4)
    _, dist = path.closest(np.array([[0.0, 0.0], [0.5, 0.0]]))
    np.testing.assert_allclose(dist, [r, 0.5 - r], atol=1e-4)
    with pytest.raises(ValueError, match="radius"):
        circle_path(0.0)
