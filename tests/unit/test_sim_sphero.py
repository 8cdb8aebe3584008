"""The Sphero stand-in (sim/sphero.py) and its sim-bridge session: the command mapping applied,
dt = 4/60 s on a 60 fps frame grid, textures from the layout, random starts, the LED patches."""

from __future__ import annotations

import math

import numpy as np
import pytest
from adnode_ros.hardware.sphero_commands import SpheroCommandMapper
from adnode_ros.perception.blob_tracker import BlobTracker
from adnode_ros.perception.camera import CameraIntrinsics
from adnode_ros.robots.frames import wrap_angle
from adnode_ros.robots.sphero import heading_of, read_layout, yaw_to_heading_deg
from adnode_ros.settings import SettingsError, from_mapping
from adnode_ros.sim.base import make_simulator
from adnode_ros.sim.session import NS_PER_S, SimBridgeSettings, SimSession
from adnode_ros.sim.sphero import STANDIN_SLIDING, START_MARGIN_M, SpheroSim


def forward_speed(state: np.ndarray) -> float:
    return float(state[2] * state[4] + state[3] * state[5])


def test_time_advances_exactly_four_sixtieths_per_step_in_the_sphero_layout():
    sim = make_simulator("sphero", layout="bare_table")
    assert isinstance(sim, SpheroSim) and sim.spec.name == "sphero"
    sim.reset(0, np.array([0.2, -0.1, 2.0]))
    for _ in range(15):
        state = sim.step(np.array([0.3, 0.1]))
    assert sim.time == pytest.approx(1.0, abs=1e-12) and sim.step_index == 15
    assert state.shape == (7,) and np.hypot(state[2], state[3]) == pytest.approx(1.0)
    assert heading_of(state) == pytest.approx(sim.inner.state[2])
    assert state[6] == sim.inner.state[5]   # the yaw rate, rad/s


def test_u_forward_is_a_fraction_of_the_one_metre_per_second_full_speed():
    sim = SpheroSim("bare_table")
    sim.reset(0, np.array([-1.0, 0.0, 0.0]))
    for _ in range(45):  # 3 s
        state = sim.step(np.array([0.5, 0.0]))
    assert sim.last_command.speed == 128 and not sim.last_command.reverse
    assert forward_speed(state) == pytest.approx(128 / 255, rel=0.02)
    assert abs(state[1]) < 1e-3 and heading_of(state) == pytest.approx(0.0, abs=1e-3)
    sim.reset(0, np.array([1.0, 0.0, 0.0]))
    for _ in range(45):
        state = sim.step(np.array([-0.5, 0.0]))
    assert sim.last_command.reverse and forward_speed(state) == pytest.approx(-128 / 255,
                                                                              rel=0.02)
    assert state[0] < 0.0   # drove backwards, still facing +x
    assert state[2] == pytest.approx(1.0, abs=1e-3)


def turn_to(state: np.ndarray, target: float) -> float:
    """u_turn that steers toward world heading ``target`` (the remaining error, clipped)."""
    return float(np.clip(wrap_angle(target - heading_of(state)), -math.pi / 4, math.pi / 4))


def test_u_turn_steers_relative_to_the_robot_heading_at_the_command():
    sim = SpheroSim("bare_table")
    state = sim.reset(0, np.array([0.0, 0.0, 0.5]))
    for a in [(0.0, math.pi / 8), (0.0, math.pi / 4), (0.0, -0.1)] + [(0.0, 0.0)] * 30:
        mapper = SpheroCommandMapper()
        want = mapper.command(*a, yaw_to_heading_deg(heading_of(state))).heading
        before, state = heading_of(state), sim.step(np.array(a))
        assert sim.last_command.heading == want          # the shared mapping, at the measured
    # zero steering holds whatever heading the robot has: it settles without turning back
    assert abs(float(wrap_angle(heading_of(state) - before))) < 1e-3
    assert np.hypot(state[0], state[1]) < 0.02          # turned on the spot
    assert abs(state[6]) < 1e-2                         # yaw rate settled


def test_paper_is_slippery_and_the_label_is_the_assigned_coefficient():
    """The label is the assigned coefficient; the wheels' contact is the stand-in's
    (STANDIN_SLIDING: loose paper slides on the felt)."""
    rng = np.random.default_rng(3)
    actions = np.column_stack([rng.uniform(-1, 1, 10).repeat(6),
                               rng.uniform(-math.pi / 4, math.pi / 4, 10).repeat(6)])
    paths = {}
    for layout, mu, contact in (("bare_table", 0.5, 0.5), ("all_paper", 0.2, 0.1)):
        sim = SpheroSim(layout)
        sim.reset(0, np.zeros(3))
        xs = [sim.state[:2]]
        for a in actions:
            xs.append(sim.step(a)[:2])
            assert sim.env_factors().tolist() == [mu]
        np.testing.assert_allclose(sim.inner.env_factors(), [contact, 0.005, 0.0] * 2)
        paths[layout] = float(np.sum(np.linalg.norm(np.diff(xs, axis=0), axis=1)))
    assert paths["all_paper"] < 0.95 * paths["bare_table"]   # the wheels slip on paper


def test_the_label_follows_the_robot_across_a_layout():
    sim = SpheroSim("layout1")
    for (x, y), mu, tex in (((-1.0, 0.0), 0.5, "table"), ((0.0, 0.0), 0.2, "paper"),
                            ((0.4, 0.4), 0.2, "paper"), ((0.4, -0.4), 0.5, "table")):
        sim.reset(0, np.array([x, y, 0.0]))
        assert sim.env_factors().tolist() == [mu] and sim.texture() == tex
        # each wheel gets its own texture's contact friction
        wheels = sim.inner._wheel_xy()
        contact = [STANDIN_SLIDING[sim.layout.texture_at(xy)] for xy in wheels]
        np.testing.assert_allclose(sim.inner.env_factors()[[0, 3]], contact)


def test_random_starts_lie_inside_the_table_and_follow_the_seed():
    sim = SpheroSim("layout2", random_start=True)
    table = read_layout("layout2").table
    poses = np.array([sim.reset(seed)[:2] for seed in range(40)])
    assert np.all(table.contains(poses, margin=START_MARGIN_M - 1e-9))
    assert np.ptp(poses[:, 0]) > 1.0 and np.ptp(poses[:, 1]) > 0.3   # spread over the table
    np.testing.assert_array_equal(sim.reset(7), sim.reset(7))
    assert SpheroSim("layout2").reset(7)[:2].tolist() == [0.0, 0.0]   # default: the origin


def test_tracker_finds_the_two_led_patches_on_felt_and_paper():
    sim = SpheroSim("layout1", camera=True, width=320, height=240)
    info = CameraIntrinsics.from_mapping(sim.camera_info())
    tracker = BlobTracker()
    for pose in ((-0.9, 0.3, 0.5), (0.0, 0.0, -2.0), (0.4, 0.3, 3.0)):
        sim.reset(0, np.array(pose))
        result = tracker.track(sim.render(), info)
        assert result.ok, result.reason
        assert np.hypot(result.pose.x - pose[0], result.pose.y - pose[1]) < 0.01
        assert abs(math.remainder(result.pose.theta - pose[2], 2 * math.pi)) < 0.05


def test_session_stamps_stay_on_the_60_fps_frame_grid():
    settings = SimBridgeSettings(robot="sphero", camera_fps=60.0, camera_width=64,
                                 camera_height=48, episode_steps=2, episodes=2,
                                 initial_state=(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0))
    s = SimSession(settings)
    first = s.start()
    frame_ns = [round(k * NS_PER_S / 60) for k in range(200)]
    assert first.stamp_ns == 0 and [f.stamp_ns for f in first.frames] == [0]
    _, out = s.advance(np.array([0.5, 0.0]))
    assert out.stamp_ns == frame_ns[4] == 66_666_667
    assert [f.stamp_ns for f in out.frames] == frame_ns[1:5]
    _, out = s.advance(np.array([0.5, 0.0]))
    assert out.stamp_ns == frame_ns[8] == 133_333_333 and out.episode_done
    applied, out = s.advance(np.array([0.0, 0.0]))  # answers the final state: next episode
    assert applied is None and out.episode == 1 and out.stamp_ns == frame_ns[68]  # 1 s = 60
    _, out = s.advance(np.array([0.5, 0.0]))
    assert out.stamp_ns == frame_ns[72] and [f.stamp_ns for f in out.frames] == frame_ns[69:73]
    assert out.env_factors.tolist() == [0.5]


def test_long_runs_do_not_drift_off_the_frame_grid():
    s = SimSession(SimBridgeSettings(robot="sphero", camera_fps=60.0, camera_width=32,
                                     camera_height=24))
    s.start()
    for _ in range(300):
        _, out = s.advance(np.array([0.0, 0.0]))
    assert out.stamp_ns == 20 * NS_PER_S   # 300 · 4/60 s; 300 · 66 666 667 ns would be 100 ns late


def test_sphero_settings_errors_name_the_problem(tmp_path):
    with pytest.raises(ValueError, match="whole number of frames"):
        SimBridgeSettings(robot="sphero")   # the 50 fps default does not divide 4/60 s
    SimBridgeSettings(robot="sphero", camera_enabled=False)   # no camera, no frame rule
    bad = tmp_path / "bad.yaml"
    bad.write_text("table: {x: [0, 1]}\n")
    with pytest.raises(SettingsError, match=r"bad.yaml: table: needs x"):
        from_mapping(SimBridgeSettings, {"robot": "sphero", "camera_fps": 60.0,
                                         "layout": str(bad)}, source="params.yaml")
    with pytest.raises(ValueError, match="whole number of camera frames"):
        SimBridgeSettings(robot="sphero", camera_fps=60.0, episode_gap_s=0.51)
    assert not SimBridgeSettings(robot="sphero", camera_enabled=False).publishes_env_factors
    assert SimBridgeSettings(robot="diffdrive").publishes_env_factors


def test_the_firmware_loop_turns_45_degrees_within_three_steps_without_overshoot():
    """Steering toward a heading 45° away (u_turn = the remaining error each step)."""
    sim = SpheroSim("bare_table")
    state = sim.reset(0, np.zeros(3))
    headings = []
    for _ in range(12):
        state = sim.step(np.array([0.0, turn_to(state, math.pi / 4)]))
        headings.append(heading_of(state))
    target = math.radians(45)   # sent heading 315° clockwise
    assert headings[2] > 0.8 * target                     # 60 Hz PID: most of it in 0.2 s
    assert max(headings) < 1.05 * target                  # and no overshoot
    assert headings[-1] == pytest.approx(target, abs=0.01)
    assert sim.step_index == 12 and sim.inner.step_index == 48
    with pytest.raises(ValueError, match="multiple of 4"):
        sim.step(np.zeros(2), render_frames=2)


#: A turn-and-drive sequence from rest: 10 steps at 0.6, then 9 steps at 0.6 steering toward
#: a heading 45° to the left (None: u_turn = the remaining error), then 6 steps of stop.
TURN_AND_DRIVE = [(0.6, 0.0)] * 10 + [(0.6, None)] * 9 + [(0.0, 0.0)] * 6


def test_the_same_commands_on_table_and_on_paper_give_responses_that_differ():
    """sim/sphero.py's texture model, measured: on paper the wheels slip at speed changes and in
    the turn (≥ 20 % less distance after the first 10 steps, a turn at least twice as slow, a
    stop at least 3× slower)."""
    runs = {}
    for layout in ("bare_table", "all_paper"):
        sim = SpheroSim(layout)
        xs = [sim.reset(0, np.array([-1.0, 0.0, 0.0]))]
        for forward, turn in TURN_AND_DRIVE:
            u_turn = turn_to(xs[-1], math.pi / 4) if turn is None else turn
            xs.append(sim.step(np.array([forward, u_turn])))
        runs[layout] = np.array(xs)
    table, paper = runs["bare_table"], runs["all_paper"]
    out = {k: float(np.linalg.norm(x[10, :2] - x[0, :2])) for k, x in runs.items()}
    assert out["all_paper"] < 0.8 * out["bare_table"]          # measured 0.17 vs 0.30 m
    turned = {k: int(np.argmax(np.degrees(np.unwrap(np.arctan2(x[:, 3], x[:, 2]))) > 40))
              for k, x in runs.items()}
    assert turned["bare_table"] > 10 and turned["all_paper"] - 10 >= 2 * (turned["bare_table"] - 10)
    speed = {k: float(np.linalg.norm(x[-1, 4:6])) for k, x in runs.items()}
    assert speed["all_paper"] > 3 * speed["bare_table"]        # measured 0.39 vs 0.07 m/s
    assert np.linalg.norm(table[-1, :2] - paper[-1, :2]) > 0.1  # measured 0.17 m


def test_a_run_that_leaves_the_table_ends_there():
    """With ``end_off_table`` the bridge ends the episode at the first state whose centre lies
    off the layout's table (the stand-in has no walls); without it the robot drives on."""
    table = read_layout("bare_table").table
    start = (table.x_max - 0.05, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)   # 5 cm from the edge, facing it
    for end in (True, False):
        s = SimSession(SimBridgeSettings(robot="sphero", camera_enabled=False, episodes=1,
                                         episode_steps=40, initial_state=start,
                                         end_off_table=end))
        out = s.start()
        while not out.episode_done:
            _, out = s.advance(np.array([0.8, 0.0]))
        assert (out.state[0] > table.x_max) == end or not end
        assert (out.episode_step < 40) == end
    with pytest.raises(ValueError, match="end_off_table applies to the sphero"):
        SimBridgeSettings(robot="diffdrive", end_off_table=True)
