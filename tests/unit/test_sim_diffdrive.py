from dataclasses import dataclass

"""MuJoCo diff-drive: the paper's friction effect, per-wheel friction, goal reaching, seeding,
the overhead camera (no ROS)."""

import numpy as np
import pytest
from adnode_ros.robots.diffdrive import NON_SLIPPERY, SLIPPERY, SPEC
from adnode_ros.robots.frames import wrap_angle
from adnode_ros.settings import setting
from adnode_ros.sim import make_simulator
from adnode_ros.sim.diffdrive import (
    PATCH_DIAMETER,
    PATCH_HEIGHT,
    PATCH_SEPARATION,
    TRACK_WIDTH,
    DiffDriveSim,
)
from adnode_ros.sim.friction_fields import make_field

#: Scripted turn-then-drive controller on ground truth (test 3).
GOAL_TOLERANCE = 0.01    # m
GOAL_STEP_LIMIT = 120
IMAGE_W, IMAGE_H = 320, 240


def path_and_turn(states: np.ndarray) -> tuple[float, float]:
    """Path length (m) and |heading change| (rad, unwrapped) of states [T, 6]."""
    length = np.sum(np.linalg.norm(np.diff(states[:, :2], axis=0), axis=1))
    return float(length), float(abs(np.sum(wrap_angle(np.diff(states[:, 2])))))


def rollout(sim: DiffDriveSim, actions, seed=0, start=None) -> np.ndarray:
    states = [sim.reset(seed, start)]
    states += [sim.step(a) for a in actions]
    return np.array(states)


def test_factory_builds_the_simulator_and_reports_the_paper_sets():
    sim = make_simulator("diffdrive", field="slippery", seed=1)
    assert isinstance(sim, DiffDriveSim) and sim.dt == 0.04 and sim.spec is SPEC
    np.testing.assert_allclose(sim.env_factors(), SLIPPERY + SLIPPERY)
    assert sim.env_factors().shape == (SPEC.ne,)
    np.testing.assert_allclose(sim.reset(1, [0.2, -0.3, 1.0]), [0.2, -0.3, 1.0, 0, 0, 0],
                               atol=1e-9)
    sim.step([0.0, 0.0])
    assert sim.time == pytest.approx(0.04) and sim.step_index == 1


def test_slippery_ground_travels_shorter_and_turns_less():
    """Paper Fig. "env": [0.5, 0.5] held for 80 steps from rest at the origin."""
    actions = [[0.5, 0.5]] * 80
    grip = path_and_turn(rollout(DiffDriveSim(field="non_slippery"), actions))
    slip = path_and_turn(rollout(DiffDriveSim(field="slippery"), actions))
    assert slip[0] < 0.95 * grip[0], (grip, slip)
    assert slip[1] < 0.6 * grip[1], (grip, slip)
    assert grip[0] > 1.0 and slip[1] > 0.5                       # both actually move and turn


@pytest.mark.parametrize("field,start,left,right", [
    # facing +y on the stripes' x = 0 boundary: left wheel at x < 0 (S), right at x > 0 (N)
    ("stripes", [0.0, 0.3, np.pi / 2], SLIPPERY, NON_SLIPPERY),
    # facing +x on the quadrants' y = 0 boundary at x > 0: left wheel y > 0 (S), right (N)
    ("quadrants", [0.3, 0.0, 0.0], SLIPPERY, NON_SLIPPERY),
])
def test_wheels_straddling_a_boundary_see_different_frictions(field, start, left, right):
    sim = DiffDriveSim(field=field)
    sim.reset(0, start)
    for k in range(3):
        np.testing.assert_allclose(sim.env_factors(), list(left) + list(right))
        np.testing.assert_allclose(sim.model.geom_friction[sim.model.geom("left_wheel").id],
                                   left)
        np.testing.assert_allclose(sim.model.geom_friction[sim.model.geom("right_wheel").id],
                                   right)
        sim.step([0.0, 0.0])
    wheel_gap = np.linalg.norm(sim.data.body("left_wheel").xpos - sim.data.body("right_wheel")
                               .xpos)
    assert wheel_gap == pytest.approx(TRACK_WIDTH, abs=1e-3)


def test_scripted_controller_reaches_the_centre_on_slippery_ground():
    sim = DiffDriveSim(field="slippery")
    state = sim.reset(0, [1.0, 0.8, 0.0])
    controller = TurnThenDrive()  # scripted, on ground truth (below)
    for step in range(1, GOAL_STEP_LIMIT + 1):
        state = sim.step(controller(state))
        if np.hypot(state[0], state[1]) < GOAL_TOLERANCE:
            break
    assert np.hypot(state[0], state[1]) < GOAL_TOLERANCE, (step, state)
    assert np.all(np.abs(state[3:5]) < 1.0)                      # arrives under control


def test_same_seed_same_trajectory_and_seeds_differ_on_the_time_varying_field():
    actions = np.random.default_rng(0).uniform(-1, 1, size=(40, 2))

    def run(seed):
        sim = DiffDriveSim(field=make_field("time_varying", period_steps=5))
        states = [sim.reset(seed, [0.1, -0.2, 0.5])]
        env = [sim.env_factors()]
        for a in actions:
            states.append(sim.step(a))
            env.append(sim.env_factors())
        return np.array(states), np.array(env)

    (s1, e1), (s2, e2), (s3, e3) = run(7), run(7), run(8)
    np.testing.assert_array_equal(s1, s2)
    np.testing.assert_array_equal(e1, e2)
    assert not np.allclose(e1, e3) and not np.allclose(s1, s3)
    # the field redraws every 5 steps and is the same under both wheels
    assert np.all(e1[:5] == e1[0]) and not np.allclose(e1[5], e1[4])
    np.testing.assert_array_equal(e1[:, :3], e1[:, 3:])
    # a reset repeats the episode on the same simulator object
    sim = DiffDriveSim(field="radial")
    first = rollout(sim, actions[:10], seed=2, start=[0.5, 0.0, 0.0])
    np.testing.assert_array_equal(first, rollout(sim, actions[:10], seed=2,
                                                 start=[0.5, 0.0, 0.0]))


def test_reset_with_velocities_and_bad_inputs():
    sim = DiffDriveSim()
    state = sim.reset(0, [0.0, 0.0, np.pi / 2, 0.0, 0.4, 0.5])
    np.testing.assert_allclose(state, [0.0, 0.0, np.pi / 2, 0.0, 0.4, 0.5], atol=1e-9)
    with pytest.raises(ValueError, match="NaN"):
        sim.step([np.nan, 0.0])
    with pytest.raises(ValueError, match="initial_state"):
        sim.reset(0, [0.0, 0.0])
    with pytest.raises(ValueError, match="camera"):
        sim.render()


def colour_blob(img_bgr: np.ndarray, channel: int) -> tuple[float, float, int]:
    """Pixel centroid (u, v) and pixel count of the saturated pixels of one BGR channel."""
    others = [c for c in range(3) if c != channel]
    mask = (img_bgr[..., channel] > 200) & np.all(img_bgr[..., others] < 60, axis=-1)
    vs, us = np.nonzero(mask)
    assert len(us) > 10, "patch not visible"
    return float(us.mean()), float(vs.mean()), len(us)


@pytest.fixture(scope="module")
def camera_sim():
    sim = DiffDriveSim(field="checkerboard", camera=True, width=IMAGE_W, height=IMAGE_H)
    yield sim
    sim.close()


@pytest.mark.parametrize("pose", [[0.4, -0.3, 0.8], [-0.95, 0.9, -2.5]])
def test_camera_shows_the_patches_where_project_puts_them(camera_sim, pose):
    sim = camera_sim
    sim.reset(0, pose)
    img = sim.render()
    assert img.shape == (IMAGE_H, IMAGE_W, 3) and img.dtype == np.uint8
    front, rear = sim.patch_positions()
    assert front[2] == pytest.approx(PATCH_HEIGHT, abs=2e-3)
    assert np.linalg.norm(front[:2] - rear[:2]) == pytest.approx(PATCH_SEPARATION, abs=1e-3)
    *red, red_px = colour_blob(img, 2)
    *blue, blue_px = colour_blob(img, 0)
    np.testing.assert_allclose(red, sim.project(front), atol=1.0)
    np.testing.assert_allclose(blue, sim.project(rear), atol=1.0)
    # each blob is a 40 mm disc seen from the camera
    focal = sim.camera_info()["K"][0]
    disc_px = np.pi * (PATCH_DIAMETER / 2 * focal / (sim.camera_info()["position"][2]
                                                    - PATCH_HEIGHT)) ** 2
    assert red_px == pytest.approx(disc_px, rel=0.3) and blue_px == pytest.approx(disc_px, rel=0.3)
    # front ahead of rear along the heading (image u = +x, v = −y)
    du, dv = red[0] - blue[0], red[1] - blue[1]
    assert abs(wrap_angle(np.arctan2(-dv, du) - pose[2])) < 0.1


def test_camera_sees_the_arena_plus_margin_and_info_is_consistent(camera_sim):
    info = camera_sim.camera_info()
    assert (info["width"], info["height"]) == (IMAGE_W, IMAGE_H)
    k = np.array(info["K"]).reshape(3, 3)
    rot = np.array(info["rotation"]).reshape(3, 3)
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(rot[:, 2], [0, 0, -1], atol=1e-12)   # optical z looks down
    assert np.array(info["P"]).reshape(3, 4)[:, :3].tolist() == k.tolist()
    for corner in ([1.15, 1.15], [-1.15, -1.15], [1.15, -1.15], [-1.15, 1.15]):
        u, v = camera_sim.project([*corner, PATCH_HEIGHT])
        assert 0 <= u <= IMAGE_W - 1 and 0 <= v <= IMAGE_H - 1, corner
    u, v = camera_sim.project([0.5, 0.5, 0.0])
    assert u > k[0, 2] and v < k[1, 2]                              # +x right, +y up


def test_step_renders_frames_evenly_within_the_step(camera_sim):
    sim = camera_sim
    sim.reset(0, [0.0, 0.0, 0.0])
    sim.step([0.8, 0.0], render_frames=2)
    times = [t for t, _ in sim.last_frames]
    np.testing.assert_allclose(times, [0.02, 0.04])
    np.testing.assert_array_equal(sim.last_frames[-1][1], sim.render())
    assert not np.array_equal(sim.last_frames[0][1], sim.last_frames[1][1])
    assert sim.frames_per_step == 2
    sim.step([0.0, 0.0])
    assert sim.last_frames == []


def test_plot_trajectory_writes_pngs(tmp_path):
    from adnode_ros.robots import get_robot
    from adnode_ros.sim.plotting import plot_trajectory

    states = rollout(DiffDriveSim(field="radial"), [[0.5, 0.5]] * 20)
    png = plot_trajectory(states, SPEC, tmp_path / "dd.png", title="radial",
                          field=make_field("radial"))
    msd = get_robot("msd")
    other = plot_trajectory(np.zeros((5, msd.nx)), msd, tmp_path / "msd.png")
    assert png.stat().st_size > 1000 and other.stat().st_size > 1000
    with pytest.raises(ValueError, match="states must be"):
        plot_trajectory(np.zeros((5, 2)), SPEC, tmp_path / "bad.png")


# A scripted turn-then-drive controller on ground truth: turns on the spot toward the goal, then
# drives with heading correction and slows down linearly inside ``slow_radius`` (the goal task's
# feasibility on the simulator, independent of any learned model).
@dataclass(frozen=True)
class TurnThenDriveSettings:
    """Gains of the scripted controller (state [x, y, θ, ẋ, ẏ, ω] in, [u_forward, u_turn] out)."""

    goal: tuple[float, float] = setting((0.0, 0.0), "goal position, m")
    turn_gain: float = setting(2.0, "u_turn per rad of heading error")
    align_tol: float = setting(0.3, "heading error (rad) below which the robot drives")
    cruise_speed: float = setting(0.6, "forward speed set-point far from the goal, m/s")
    slow_radius: float = setting(0.3, "distance (m) inside which the speed falls linearly")
    min_speed: float = setting(0.03, "forward speed set-point at the goal, m/s")


class TurnThenDrive:
    """Turn toward the goal, then drive to it (see module docstring)."""

    def __init__(self, settings: TurnThenDriveSettings = TurnThenDriveSettings()) -> None:
        self.s = settings

    def __call__(self, state: np.ndarray) -> np.ndarray:
        """Action [u_forward, u_turn] for the diff-drive state [6]."""
        x, y, th = state[0], state[1], state[2]
        dx, dy = self.s.goal[0] - x, self.s.goal[1] - y
        dist = float(np.hypot(dx, dy))
        err = float(wrap_angle(np.arctan2(dy, dx) - th))
        u_turn = float(np.clip(self.s.turn_gain * err, -1.0, 1.0))
        if abs(err) > self.s.align_tol:
            return np.array([0.0, u_turn])
        speed = self.s.min_speed + (self.s.cruise_speed - self.s.min_speed) \
            * min(dist / self.s.slow_radius, 1.0)
        return np.array([speed * np.cos(err), u_turn])
