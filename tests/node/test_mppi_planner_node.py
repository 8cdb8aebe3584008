"""In-process rclpy tests of mppi_planner with real messages: realtime staleness on a /clock
the test publishes, NaN odometry, the lock-step watchdog and answered stamps, action bounds."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from adnode_ros.data.messages import latent_labels
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.nodes.mppi_planner import MPPIPlanner
from adnode_ros.robots import get_robot
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry, Path
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

SPEC = get_robot("diffdrive")
NS = 1_000_000_000
STEP_NS = 40_000_000
NZ = 8
#: Small planner so each step is quick (the node's behaviour does not depend on N, H).
FAST_MPPI = {"num_samples": 64, "horizon": 5}
ODOM_TIMEOUT_S = 0.2
LOCKSTEP_WAIT_S = 0.2
STATE = (0.5, -0.3, 1.0, 0.0, 0.0, 0.0)
#: The probe's topics.
CMD, PATH, ODOM, LATENT, CLOCK = "/cmd_vel", "/robot/planned_path", "/robot/odom", \
    "/robot/latent", "/clock"


def planner_probe(ros):
    """The test node: publishes odometry, latents and /clock; records commands (with their
    arrival times), planned paths and diagnostics."""
    return ros.probe("planner_probe",
                     listen={PATH: Path, CMD: Twist, "/diagnostics": DiagnosticArray},
                     publish={ODOM: Odometry, LATENT: JointState, CLOCK: Clock})


def step_statuses(probe) -> list[dict[str, str]]:
    """The planner's per-step diagnostics (those with a ``stamp_ns``), in arrival order."""
    return [s for s in probe.status("mppi_planner") if "stamp_ns" in s]


def odom(probe, stamp: int, state=STATE) -> None:
    probe.send(ODOM, conv.odometry(SPEC, np.array(state, dtype=float), stamp))


def latent(probe, stamp: int, complete: bool = True, z=None) -> None:
    z = np.zeros(NZ) if z is None else z
    probe.send(LATENT, conv.joint_state(latent_labels(NZ), np.append(z, float(complete)), stamp))


def clock(probe, stamp: int) -> None:
    probe.send(CLOCK, Clock(clock=conv.stamp_msg(stamp)))


def step_diagnostics(ros, probe, stamp: int) -> dict[str, str]:
    """The planner's per-step diagnostics for ``stamp`` (waits for them)."""
    assert ros.spin_until(lambda: any(s["stamp_ns"] == str(stamp)
                                      for s in step_statuses(probe))), \
        f"no step diagnostics for {stamp}"
    return next(s for s in step_statuses(probe) if s["stamp_ns"] == str(stamp))


def command_actions(probe) -> list[tuple[float, float]]:
    return [(m.linear.x, m.angular.z) for m in probe.got[CMD]]


@pytest.fixture()
def make_graph(ros, model_dir):
    def make(**params):
        overrides = [Parameter(k, value=v) for k, v in
                     {"model_path": str(model_dir), **FAST_MPPI, **params}.items()]
        planner = ros.add(MPPIPlanner(parameter_overrides=overrides))
        probe = planner_probe(ros)
        assert ros.spin_until(lambda: probe.linked(ODOM, LATENT, CMD)
                              and probe.count_subscribers("/diagnostics") > 0)
        return planner, probe

    return make


def is_safe(action) -> bool:
    return tuple(action) == SPEC.safe_action


def test_realtime_stale_clock_and_nan_odometry_give_the_safe_command(make_graph, ros):
    planner, probe = make_graph(mode="realtime", use_sim_time=True,
                                odom_timeout_s=ODOM_TIMEOUT_S)
    cmds = probe.got[CMD]
    t0 = 10 * NS
    assert ros.spin_until(lambda: probe.linked(CLOCK))
    clock(probe, t0)
    assert ros.spin_until(lambda: planner.get_clock().now().nanoseconds == t0)
    # one command per odometry message (history incomplete: a warm-up action, not zero)
    odom(probe, t0)
    latent(probe, t0, complete=False)
    assert ros.spin_until(lambda: len(cmds) == 1)
    assert not is_safe(command_actions(probe)[0])
    assert step_diagnostics(ros, probe, t0)["source"] == "warmup"
    # the clock moves on, still within the odometry timeout: nothing new
    clock(probe, t0 + round(0.5 * ODOM_TIMEOUT_S * NS))
    ros.spin_for(0.3)
    assert len(cmds) == 1
    # past the timeout: the next command is the safe one
    clock(probe, t0 + round(1.5 * ODOM_TIMEOUT_S * NS))
    assert ros.spin_until(lambda: len(cmds) >= 2, timeout=5.0)
    assert is_safe(command_actions(probe)[1])
    assert ros.spin_until(lambda: "stale" in step_statuses(probe)[-1]["message"])

    # fresh odometry again: a planned command; then NaN odometry: the safe one for it
    t1 = t0 + 2 * round(ODOM_TIMEOUT_S * NS)
    clock(probe, t1)
    assert ros.spin_until(lambda: planner.get_clock().now().nanoseconds == t1)
    latent(probe, t1, complete=True)
    odom(probe, t1)
    assert step_diagnostics(ros, probe, t1)["source"] == "plan"
    t2 = t1 + STEP_NS
    clock(probe, t2)
    assert ros.spin_until(lambda: planner.get_clock().now().nanoseconds == t2)
    ros.spin_for(0.2)   # deliver what was sent while the clock was stale
    n = len(cmds)
    assert not is_safe(command_actions(probe)[-1])   # the planned command for t1 came last
    odom(probe, t2, state=(math.nan, 0.0, 0.0, 0.0, 0.0, 0.0))
    step = step_diagnostics(ros, probe, t2)
    assert step["source"] == "safe" and "non-finite odometry" in step["message"]
    assert ros.spin_until(lambda: len(cmds) == n + 1, timeout=2.0)
    assert is_safe(command_actions(probe)[n])
    ros.spin_for(0.1)
    assert len(cmds) == n + 1


def test_lockstep_watchdog_publishes_the_safe_command_once(make_graph, ros):
    planner, probe = make_graph(mode="lockstep", lockstep_wait_s=LOCKSTEP_WAIT_S)
    cmds = probe.got[CMD]
    watchdog_s = 2 * LOCKSTEP_WAIT_S
    # before any latent the graph is starting up: the step waits, the watchdog is not armed
    odom(probe, 0)
    ros.spin_for(2 * watchdog_s)
    assert not cmds
    latent(probe, 0, complete=False)
    assert ros.spin_until(lambda: len(cmds) == 1, timeout=2.0)
    assert step_diagnostics(ros, probe, 0)["source"] == "warmup"
    # odometry without its latent: after the watchdog, exactly one safe command
    t1, t2, t3 = STEP_NS, 2 * STEP_NS, 3 * STEP_NS
    sent = time.monotonic()
    odom(probe, t1)
    assert ros.spin_until(lambda: len(cmds) == 2, timeout=5.0)
    assert probe.arrival[CMD][1] - sent >= 0.9 * watchdog_s
    assert is_safe(command_actions(probe)[1])
    assert "watchdog: no latent" in step_diagnostics(ros, probe, t1)["message"]
    ros.spin_for(2 * watchdog_s)
    assert len(cmds) == 2
    # the late latent (and a repeated odometry) for the answered stamp are ignored
    latent(probe, t1)
    odom(probe, t1)
    ros.spin_for(0.3)
    assert len(cmds) == 2
    # the next step is answered as soon as odometry and latent have both arrived
    latent(probe, t2, complete=False)
    ros.spin_for(0.1)
    assert len(cmds) == 2
    odom(probe, t2)
    assert ros.spin_until(lambda: len(cmds) == 3, timeout=2.0)
    assert step_diagnostics(ros, probe, t2)["source"] == "warmup"
    # a step heard of only from /clock (its odometry lost): one safe command after the watchdog
    clock(probe, t3)
    assert ros.spin_until(lambda: len(cmds) == 4, timeout=5.0)
    assert is_safe(command_actions(probe)[3])
    assert "no odometry and latent" in step_diagnostics(ros, probe, t3)["message"]
    ros.spin_for(2 * watchdog_s)
    assert len(cmds) == 4
    assert int(planner.session.counts["watchdog"]) == 2


def test_commands_stay_within_the_bounds(make_graph, ros):
    low, high = (-0.3, -0.2), (0.25, 0.2)
    # random states anywhere in the arena each step: no jump check (test_planner_faults.py)
    _, probe = make_graph(mode="lockstep", action_low=list(low),
                          action_high=list(high), noise_sigma=[2.0, 2.0],
                          max_odom_jump_m=0.0)
    cmds = probe.got[CMD]
    rng = np.random.default_rng(0)
    steps = 12
    for k in range(steps):
        stamp = k * STEP_NS
        state = np.concatenate([rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi, 1),
                                rng.normal(0, 0.5, 3)])
        odom(probe, stamp, state)
        latent(probe, stamp, complete=k >= 3, z=rng.normal(0, 3.0, NZ))
        assert ros.spin_until(lambda n=k + 1: len(cmds) == n, timeout=5.0)
    step_diagnostics(ros, probe, (steps - 1) * STEP_NS)
    actions = np.array(command_actions(probe))
    assert np.all(actions >= np.array(low) - 1e-12) and np.all(actions <= np.array(high) + 1e-12)
    assert {s["source"] for s in step_statuses(probe)} == {"warmup", "plan"}
    # a planned step also publishes the optimal rollout, H+1 poses stamped from its step
    assert ros.spin_until(lambda: probe.got[PATH])
    path = probe.got[PATH][-1]
    assert len(path.poses) == FAST_MPPI["horizon"] + 1 and path.header.frame_id == "odom"
    assert conv.stamp_ns(path.poses[1].header.stamp) - conv.stamp_ns(path.header.stamp) == STEP_NS


def test_each_critics_weights_are_parameters_of_their_own(ros, model_dir):
    """``<critic>.<weight>`` parameters reach that critic's section only; a weight the critic
    does not have is an unknown parameter."""
    from adnode_ros.control.mppi import MPPISettings
    from adnode_ros.settings import SettingsError

    base = {"model_path": str(model_dir), **FAST_MPPI}
    planner = ros.add(MPPIPlanner(parameter_overrides=[
        Parameter(k, value=v) for k, v in {**base, "path_critic.w_position": 7.0}.items()]))
    assert planner.mppi_settings.path_critic.w_position == 7.0
    assert planner.mppi_settings.goal_critic == MPPISettings().goal_critic
    assert planner.get_parameter("goal_critic.w_heading").value == 0.5
    with pytest.raises(SettingsError, match="path_critic.w_quaternion"):
        MPPIPlanner(parameter_overrides=[
            Parameter(k, value=v) for k, v in {**base, "path_critic.w_quaternion": 1.0}.items()])


def test_rollout_markers_come_every_few_planned_steps_with_the_count_and_horizon(ros, model_dir):
    from visualization_msgs.msg import MarkerArray

    overrides = {"model_path": str(model_dir), **FAST_MPPI, "mode": "lockstep",
                 "publish_rollouts": True, "rollouts_count": 6, "rollouts_every": 3}
    ros.add(MPPIPlanner(parameter_overrides=[Parameter(k, value=v)
                                             for k, v in overrides.items()]))
    probe = ros.probe("rollouts_probe", listen={CMD: Twist, "/mppi/rollouts": MarkerArray},
                      publish={ODOM: Odometry, LATENT: JointState})
    assert ros.spin_until(lambda: probe.linked(ODOM, LATENT, CMD, "/mppi/rollouts"))
    warmup, planned = 2, 7
    for k in range(warmup + planned):
        odom(probe, k * STEP_NS)
        latent(probe, k * STEP_NS, complete=k >= warmup)
        assert ros.spin_until(lambda n=k + 1: len(probe.got[CMD]) == n, timeout=5.0)
    assert ros.spin_until(lambda: len(probe.got["/mppi/rollouts"]) == 3)   # planned 0, 3, 6
    ros.spin_for(0.3)
    got = probe.got["/mppi/rollouts"]
    assert len(got) == 3
    stamps = [conv.stamp_ns(m.markers[0].header.stamp) for m in got]
    assert stamps == [(warmup + i) * STEP_NS for i in (0, 3, 6)]
    for msg in got:
        lines = [m for m in msg.markers if m.ns == "mppi_rollouts"]
        assert len(lines) == 6
        assert all(len(m.points) == FAST_MPPI["horizon"] + 1 for m in lines)
        start = lines[0].points[0]   # row 0 of every rollout: the state planned from (float32)
        assert (start.x, start.y) == pytest.approx(STATE[:2], abs=1e-6)
