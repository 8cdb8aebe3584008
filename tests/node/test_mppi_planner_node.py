"""In-process rclpy tests of mppi_planner with real messages: realtime staleness on a /clock
the test publishes, NaN odometry, the lock-step watchdog and answered stamps, action bounds."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import rclpy
from adnode_ros.data.messages import latent_labels
from adnode_ros.nodes import conversions as conv
from adnode_ros.nodes.common import LOCKSTEP_QOS
from adnode_ros.nodes.mppi_planner import MPPIPlanner
from adnode_ros.robots import get_robot
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry, Path
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from ros_spin import spin_until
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


class Probe:
    """Publishes odometry, latents and /clock; records commands and planner diagnostics."""

    def __init__(self, node) -> None:
        self.node = node
        self.cmds: list[tuple[float, Twist]] = []
        self.steps: list[dict[str, str]] = []
        self.paths: list[Path] = []
        node.create_subscription(Path, "/robot/planned_path", self.paths.append, LOCKSTEP_QOS)
        node.create_subscription(Twist, "/cmd_vel",
                                 lambda m: self.cmds.append((time.monotonic(), m)),
                                 LOCKSTEP_QOS)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, LOCKSTEP_QOS)
        self.pub_odom = node.create_publisher(Odometry, "/robot/odom", LOCKSTEP_QOS)
        self.pub_latent = node.create_publisher(JointState, "/robot/latent", LOCKSTEP_QOS)
        self.pub_clock = node.create_publisher(Clock, "/clock", LOCKSTEP_QOS)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name == "mppi_planner" and "stamp_ns" in values:
                self.steps.append(dict(values, message=status.message))

    def odom(self, stamp: int, state=STATE) -> None:
        self.pub_odom.publish(conv.odometry(SPEC, np.array(state, dtype=float), stamp))

    def latent(self, stamp: int, complete: bool = True, z=None) -> None:
        z = np.zeros(NZ) if z is None else z
        self.pub_latent.publish(conv.joint_state(latent_labels(NZ),
                                                 np.append(z, float(complete)), stamp))

    def clock(self, stamp: int) -> None:
        self.pub_clock.publish(Clock(clock=conv.stamp_msg(stamp)))

    def step(self, ex, stamp: int) -> dict[str, str]:
        """The planner's per-step diagnostics for ``stamp`` (waits for them)."""
        assert spin_until(ex, lambda: any(s["stamp_ns"] == str(stamp) for s in self.steps)), \
            f"no step diagnostics for {stamp}"
        return next(s for s in self.steps if s["stamp_ns"] == str(stamp))

    def actions(self) -> list[tuple[float, float]]:
        return [(m.linear.x, m.angular.z) for _, m in self.cmds]


def spin_for(ex, seconds: float) -> None:
    spin_until(ex, lambda: False, timeout=seconds)


@pytest.fixture()
def make_graph(model_dir):
    made = []

    def make(**params):
        rclpy.init()
        overrides = [Parameter(k, value=v) for k, v in
                     {"model_path": str(model_dir), **FAST_MPPI, **params}.items()]
        planner = MPPIPlanner(parameter_overrides=overrides)
        probe = Probe(rclpy.create_node("planner_probe"))
        ex = SingleThreadedExecutor()
        ex.add_node(planner)
        ex.add_node(probe.node)
        made.append((ex, planner, probe))
        assert spin_until(ex, lambda: probe.pub_odom.get_subscription_count() > 0
                          and probe.pub_latent.get_subscription_count() > 0
                          and probe.node.count_subscribers("/diagnostics") > 0
                          and len(probe.node.get_publishers_info_by_topic("/cmd_vel")) > 0)
        return planner, probe, ex

    yield make
    for ex, planner, probe in made:
        ex.shutdown()
        planner.destroy_node()
        probe.node.destroy_node()
    rclpy.try_shutdown()


def is_safe(action) -> bool:
    return tuple(action) == SPEC.safe_action


def test_realtime_stale_clock_and_nan_odometry_give_the_safe_command(make_graph):
    planner, probe, ex = make_graph(mode="realtime", use_sim_time=True,
                                    odom_timeout_s=ODOM_TIMEOUT_S)
    t0 = 10 * NS
    assert spin_until(ex, lambda: probe.pub_clock.get_subscription_count() > 0)
    probe.clock(t0)
    assert spin_until(ex, lambda: planner.get_clock().now().nanoseconds == t0)
    # one command per odometry message (history incomplete: a warm-up action, not zero)
    probe.odom(t0)
    probe.latent(t0, complete=False)
    assert spin_until(ex, lambda: len(probe.cmds) == 1)
    assert not is_safe(probe.actions()[0])
    assert probe.step(ex, t0)["source"] == "warmup"
    # the clock moves on, still within the odometry timeout: nothing new
    probe.clock(t0 + round(0.5 * ODOM_TIMEOUT_S * NS))
    spin_for(ex, 0.3)
    assert len(probe.cmds) == 1
    # past the timeout: the next command is the safe one
    probe.clock(t0 + round(1.5 * ODOM_TIMEOUT_S * NS))
    assert spin_until(ex, lambda: len(probe.cmds) >= 2, timeout=5.0)
    assert is_safe(probe.actions()[1])
    assert spin_until(ex, lambda: "stale" in probe.steps[-1]["message"])

    # fresh odometry again: a planned command; then NaN odometry: the safe one for it
    t1 = t0 + 2 * round(ODOM_TIMEOUT_S * NS)
    probe.clock(t1)
    assert spin_until(ex, lambda: planner.get_clock().now().nanoseconds == t1)
    probe.latent(t1, complete=True)
    probe.odom(t1)
    assert probe.step(ex, t1)["source"] == "plan"
    t2 = t1 + STEP_NS
    probe.clock(t2)
    assert spin_until(ex, lambda: planner.get_clock().now().nanoseconds == t2)
    spin_for(ex, 0.2)   # deliver what was sent while the clock was stale
    n = len(probe.cmds)
    assert not is_safe(probe.actions()[-1])   # the planned command for t1 came last
    probe.odom(t2, state=(math.nan, 0.0, 0.0, 0.0, 0.0, 0.0))
    step = probe.step(ex, t2)
    assert step["source"] == "safe" and "non-finite odometry" in step["message"]
    assert spin_until(ex, lambda: len(probe.cmds) == n + 1, timeout=2.0)
    assert is_safe(probe.actions()[n])
    spin_for(ex, 0.1)
    assert len(probe.cmds) == n + 1


def test_lockstep_watchdog_publishes_the_safe_command_once(make_graph):
    planner, probe, ex = make_graph(mode="lockstep", lockstep_wait_s=LOCKSTEP_WAIT_S)
    watchdog_s = 2 * LOCKSTEP_WAIT_S
    # before any latent the graph is starting up: the step waits, the watchdog is not armed
    probe.odom(0)
    spin_for(ex, 2 * watchdog_s)
    assert not probe.cmds
    probe.latent(0, complete=False)
    assert spin_until(ex, lambda: len(probe.cmds) == 1, timeout=2.0)
    assert probe.step(ex, 0)["source"] == "warmup"
    # odometry without its latent: after the watchdog, exactly one safe command
    t1, t2, t3 = STEP_NS, 2 * STEP_NS, 3 * STEP_NS
    sent = time.monotonic()
    probe.odom(t1)
    assert spin_until(ex, lambda: len(probe.cmds) == 2, timeout=5.0)
    assert probe.cmds[1][0] - sent >= 0.9 * watchdog_s
    assert is_safe(probe.actions()[1])
    assert "watchdog: no latent" in probe.step(ex, t1)["message"]
    spin_for(ex, 2 * watchdog_s)
    assert len(probe.cmds) == 2
    # the late latent (and a repeated odometry) for the answered stamp are ignored
    probe.latent(t1)
    probe.odom(t1)
    spin_for(ex, 0.3)
    assert len(probe.cmds) == 2
    # the next step is answered as soon as odometry and latent have both arrived
    probe.latent(t2, complete=False)
    spin_for(ex, 0.1)
    assert len(probe.cmds) == 2
    probe.odom(t2)
    assert spin_until(ex, lambda: len(probe.cmds) == 3, timeout=2.0)
    assert probe.step(ex, t2)["source"] == "warmup"
    # a step heard of only from /clock (its odometry lost): one safe command after the watchdog
    probe.clock(t3)
    assert spin_until(ex, lambda: len(probe.cmds) == 4, timeout=5.0)
    assert is_safe(probe.actions()[3])
    assert "no odometry and latent" in probe.step(ex, t3)["message"]
    spin_for(ex, 2 * watchdog_s)
    assert len(probe.cmds) == 4
    assert int(planner.session.counts["watchdog"]) == 2


def test_commands_stay_within_the_bounds(make_graph):
    low, high = (-0.3, -0.2), (0.25, 0.2)
    # random states anywhere in the arena each step: no jump check (test_planner_faults.py)
    _, probe, ex = make_graph(mode="lockstep", action_low=list(low),
                              action_high=list(high), noise_sigma=[2.0, 2.0],
                              max_odom_jump_m=0.0)
    rng = np.random.default_rng(0)
    steps = 12
    for k in range(steps):
        stamp = k * STEP_NS
        state = np.concatenate([rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi, 1),
                                rng.normal(0, 0.5, 3)])
        probe.odom(stamp, state)
        probe.latent(stamp, complete=k >= 3, z=rng.normal(0, 3.0, NZ))
        assert spin_until(ex, lambda n=k + 1: len(probe.cmds) == n, timeout=5.0)
    probe.step(ex, (steps - 1) * STEP_NS)
    actions = np.array(probe.actions())
    assert np.all(actions >= np.array(low) - 1e-12) and np.all(actions <= np.array(high) + 1e-12)
    assert {s["source"] for s in probe.steps} == {"warmup", "plan"}
    # a planned step also publishes the optimal rollout, H+1 poses stamped from its step
    assert spin_until(ex, lambda: probe.paths)
    path = probe.paths[-1]
    assert len(path.poses) == FAST_MPPI["horizon"] + 1 and path.header.frame_id == "odom"
    assert conv.stamp_ns(path.poses[1].header.stamp) - conv.stamp_ns(path.header.stamp) == STEP_NS
