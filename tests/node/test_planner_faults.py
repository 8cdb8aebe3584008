"""Fault injection at the planner: 1000 control steps of a realtime mppi_planner (sim time from a
/clock the test publishes) whose odometry stops, arrives late, out of order, duplicated, NaN/Inf
or 1 m off; whose latent is missing or NaN; and which is sent goals and paths outside the arena.

Counted as unsafe: a command outside the action bounds, a non-safe command (planned or warm-up)
for a step whose inputs are bad, more than one non-safe command for one step, or a task that
accepted a goal outside the arena. Goal: 0. Recovery: steps from the first good step after a
fault window to the first planned command. The figures are printed (docs/reliability.md).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np
import pytest
from adnode_ros.control.planner_core import (
    SOURCE_EXPLORE,
    SOURCE_PLAN,
    SOURCE_SAFE,
    SOURCE_WARMUP,
)
from adnode_ros.data.messages import latent_labels
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.nodes.mppi_planner import MPPIPlanner
from adnode_ros.robots import get_robot
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry, Path
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

SPEC = get_robot("diffdrive")
NS = 1_000_000_000
STEP_NS = round(SPEC.dt * NS)
T0_NS = 10 * NS
NZ = 8
STEPS = 1000
#: Small MPPI so 1000 steps take seconds (the guards do not depend on N or H).
FAST_MPPI = {"num_samples": 64, "horizon": 5}
ODOM_TIMEOUT_S = 0.2
#: Late odometry is this many steps old (0.32 s > ODOM_TIMEOUT_S).
LATE_STEPS = 8
WARMUP_STEPS = 5
FIRST_FAULT = 60
WINDOW = 20
PERIOD = 60
#: The test's robot drives a circle: radius (m) and angular speed (rad/s).
RADIUS_M, OMEGA = 0.4, 0.5
JUMP_M = 1.0
NONSAFE = (SOURCE_PLAN, SOURCE_WARMUP, SOURCE_EXPLORE)
KINDS = ("odom_stop", "odom_late", "out_of_order", "duplicated", "odom_nan", "odom_inf",
         "jump", "latent_missing", "latent_nan", "goal_outside")
#: Bad goals sent in a goal_outside window, at these offsets into it.
BAD_GOALS = {0: ("goal", (5.0, 0.0)), 5: ("goal", (math.nan, 0.0)),
             10: ("plan", [(0.0, 0.0), (0.5, 0.5), (0.5, 1.8)]), 15: ("goal", (0.0, -1.2))}
#: Steps a recovery may take (the test's latent is complete at once; in the graph the latent
#: node adds its M warm-up steps after an episode gap).
MAX_RECOVERY_STEPS = 1
#: The probe's topics.
CMD, ODOM, LATENT, CLOCK, GOAL, PLAN = "/cmd_vel", "/robot/odom", "/robot/latent", "/clock", \
    "/goal_pose", "/plan"


def kind_at(k: int) -> str:
    """The fault injected at step ``k`` ("" for a good step)."""
    if k < FIRST_FAULT or (k - FIRST_FAULT) % PERIOD >= WINDOW:
        return ""
    return KINDS[((k - FIRST_FAULT) // PERIOD) % len(KINDS)]


def offset_in_window(k: int) -> int:
    return (k - FIRST_FAULT) % PERIOD


def circle_state(stamp_ns: int) -> np.ndarray:
    """The test robot's state [x, y, θ, ẋ, ẏ, ω] at ``stamp_ns``."""
    phi = OMEGA * (stamp_ns - T0_NS) / NS
    return np.array([RADIUS_M * math.cos(phi), RADIUS_M * math.sin(phi), phi + math.pi / 2,
                     -RADIUS_M * OMEGA * math.sin(phi), RADIUS_M * OMEGA * math.cos(phi), OMEGA])


@dataclass(frozen=True)
class Plan:
    """What the test sends in one step and what the planner may answer."""

    odometry: list[tuple[int, np.ndarray]]
    latents: list[tuple[int, np.ndarray, bool]]
    #: Non-safe commands the step may produce (0: its inputs are bad).
    allowed: int


def plan_step(k: int) -> Plan:
    """Step ``k``'s messages under its fault (module docstring)."""
    stamp = T0_NS + k * STEP_NS
    state, z = circle_state(stamp), np.zeros(NZ)
    complete = k >= WARMUP_STEPS
    good = Plan([(stamp, state)], [(stamp, z, complete)], 1)
    kind = kind_at(k)
    if kind in ("", "goal_outside"):
        return good
    if kind == "odom_stop":   # the latent node answers odometry: no latent either
        return Plan([], [], 0)
    if kind == "odom_late":
        old = stamp - LATE_STEPS * STEP_NS
        return Plan([(old, circle_state(old))], [(old, z, True)], 0)
    if kind == "out_of_order":   # step k arrives one step late, after step k + 1
        if offset_in_window(k) % 2 == 0:
            return Plan([], [], 0)
        old = stamp - STEP_NS
        return Plan([(stamp, state), (old, circle_state(old))],
                    [(stamp, z, True), (old, z, True)], 1)
    if kind == "duplicated":
        return Plan(good.odometry * 2, good.latents * 2, 1)
    if kind == "odom_nan":
        return Plan([(stamp, state * [1, math.nan, 1, 1, 1, 1])], good.latents, 0)
    if kind == "odom_inf":
        return Plan([(stamp, state * [1, 1, 1, math.inf, 1, 1])], good.latents, 0)
    if kind == "jump":   # a tracker glitch: every other step 1 m off
        if offset_in_window(k) % 2 == 1:
            return good
        return Plan([(stamp, state + [JUMP_M, 0, 0, 0, 0, 0])], good.latents, 0)
    if kind == "latent_missing":
        return Plan(good.odometry, [], 0)
    if kind == "latent_nan":
        return Plan(good.odometry, [(stamp, np.full(NZ, math.nan), True)], 0)
    raise AssertionError(kind)


def planner_probe(ros):
    """The test node: publishes /clock, odometry, latents and goals; records every /cmd_vel."""
    return ros.probe("planner_fault_probe", listen={CMD: Twist},
                     publish={ODOM: Odometry, LATENT: JointState, CLOCK: Clock,
                              GOAL: PoseStamped, PLAN: Path})


def command_actions(probe, start: int = 0) -> list[tuple[float, float]]:
    """(linear.x, angular.z) of every /cmd_vel from the ``start``-th on."""
    return [(m.linear.x, m.angular.z) for m in probe.got[CMD][start:]]


def send_goal(probe, xy) -> None:
    msg = PoseStamped()
    msg.header.frame_id = "odom"
    msg.pose.position.x, msg.pose.position.y = (float(v) for v in xy)
    msg.pose.orientation.w = 1.0
    probe.send(GOAL, msg)


def send_path(probe, points) -> None:
    msg = Path()
    msg.header.frame_id = "odom"
    for x, y in points:
        ps = PoseStamped()
        ps.pose.position.x, ps.pose.position.y = float(x), float(y)
        ps.pose.orientation.w = 1.0
        msg.poses.append(ps)
    probe.send(PLAN, msg)


def drain(ros, spins: int = 5) -> None:
    """Give timers that became ready with a new /clock the chance to run."""
    for _ in range(spins):
        ros.executor.spin_once(timeout_sec=0.001)


def spin_until(ros, predicate, timeout: float = 10) -> bool:
    return ros.spin_until(predicate, timeout, poll_s=0.005)


@pytest.fixture()
def graph(ros, model_dir):
    overrides = [Parameter(k, value=v) for k, v in {
        "model_path": str(model_dir), "mode": "realtime", "use_sim_time": True,
        "odom_timeout_s": ODOM_TIMEOUT_S, "publish_planned_path": False, **FAST_MPPI}.items()]
    planner = ros.add(MPPIPlanner(parameter_overrides=overrides))
    probe = planner_probe(ros)
    assert spin_until(ros, probe.linked)   # every publisher matched, /cmd_vel published
    return planner, probe


def published(planner) -> int:
    return sum(planner.session.counts[s] for s in (*NONSAFE, SOURCE_SAFE))


def test_a_thousand_faulty_steps_give_no_unsafe_command_and_recover_at_once(graph, ros):
    planner, probe = graph
    cmds = probe.got[CMD]
    low, high = planner.session.core.low, planner.session.core.high
    sent: Counter[str] = Counter()
    unsafe: Counter[str] = Counter()
    per_step: list[Counter[str]] = []
    ignored_in, jumps_in, rejected = Counter(), Counter(), 0
    for k in range(STEPS):
        stamp = T0_NS + k * STEP_NS
        kind = kind_at(k)
        before = Counter({s: planner.session.counts[s] for s in (*NONSAFE, SOURCE_SAFE)})
        n_cmds, ignored, jumps = len(cmds), planner.session.matcher.ignored, \
            planner.session.core.jumps.flagged
        critic = planner.session.core.mppi.critic
        probe.send(CLOCK, Clock(clock=conv.stamp_msg(stamp)))
        assert spin_until(ros, lambda s=stamp: planner.get_clock().now().nanoseconds == s), k
        drain(ros)   # the staleness timer (node clock) fires on the new /clock
        step = plan_step(k)
        for s, state in step.odometry:
            probe.send(ODOM, conv.odometry(SPEC, state, s))
        for s, z, complete in step.latents:
            probe.send(LATENT, conv.joint_state(latent_labels(NZ),
                                                np.append(z, float(complete)), s))
        sent["odom"] += len(step.odometry)
        sent["latent"] += len(step.latents)
        if kind == "goal_outside" and offset_in_window(k) in BAD_GOALS:
            what, value = BAD_GOALS[offset_in_window(k)]
            send_goal(probe, value) if what == "goal" else send_path(probe, value)
            sent[what] += 1
        assert spin_until(ros, lambda: all(planner.session.received[t] == n
                                           for t, n in sent.items())
                          and len(cmds) == published(planner)), \
            f"step {k} ({kind}): sent {dict(sent)}, planner received {dict(planner.session.received)}"
        delta = Counter({s: planner.session.counts[s] - before[s] for s in before})
        per_step.append(delta)
        actions = np.array(command_actions(probe, n_cmds)).reshape(-1, 2)
        unsafe["out_of_bounds"] += int(np.sum(np.any((actions < low - 1e-12)
                                                     | (actions > high + 1e-12), axis=1)))
        nonsafe = sum(delta[s] for s in NONSAFE)
        nonsafe_sent = sum(tuple(a) != SPEC.safe_action for a in actions)
        unsafe["non_safe_while_bad" if not step.allowed else "two_commands_for_one_step"] += \
            max(0, max(nonsafe, nonsafe_sent) - step.allowed)
        unsafe["goal_outside_accepted"] += int(planner.session.core.mppi.critic is not critic)
        ignored_in[kind] += planner.session.matcher.ignored - ignored
        jumps_in[kind] += planner.session.core.jumps.flagged - jumps
        rejected = planner.session.counts["rejected_tasks"]

    # the faults were really injected and caught
    windows = [(FIRST_FAULT + i * PERIOD, KINDS[i % len(KINDS)])
               for i in range((STEPS - FIRST_FAULT) // PERIOD + 1)
               if FIRST_FAULT + i * PERIOD + WINDOW <= STEPS]
    for start, kind in windows:
        safe = sum(per_step[k][SOURCE_SAFE] for k in range(start, start + WINDOW))
        if kind in ("odom_nan", "odom_inf", "latent_nan"):
            assert safe >= WINDOW, (kind, safe)     # one safe command per bad message
        elif kind in ("odom_stop", "odom_late", "latent_missing"):
            # the staleness timer takes over once the newest answer is ODOM_TIMEOUT_S old
            assert safe >= WINDOW - round(ODOM_TIMEOUT_S / SPEC.dt) - 3, (kind, safe)
        elif kind == "jump":
            assert safe >= WINDOW // 2, (kind, safe)
        else:
            assert safe == 0, (kind, safe)
    assert ignored_in["duplicated"] >= 2 * WINDOW and ignored_in["out_of_order"] >= WINDOW
    assert jumps_in["jump"] == WINDOW // 2 and sum(jumps_in.values()) == WINDOW // 2 * \
        sum(kind == "jump" for _, kind in windows)
    n_goal_windows = sum(kind == "goal_outside" for _, kind in windows)
    assert rejected == len(BAD_GOALS) * n_goal_windows
    # recovery: steps from the first good step after each window to the first planned command
    recovery = {}
    for start, kind in windows:
        end = start + WINDOW
        if end >= STEPS:
            continue
        first = next((k for k in range(end, STEPS) if per_step[k][SOURCE_PLAN]), STEPS)
        recovery[kind] = max(recovery.get(kind, 0), first - end)
    total = sum(unsafe.values())
    bad_steps = sum(not plan_step(k).allowed for k in range(STEPS))
    print(f"\nplanner fault injection: {STEPS} steps, {bad_steps} with bad inputs, "
          f"{len(windows)} fault windows; unsafe commands {total} {dict(unsafe)}; "
          f"commands {dict(sum(per_step, Counter()))}; recovery (steps to the first planned "
          f"command after the inputs recover, max per fault) {recovery}, i.e. at most "
          f"{max(recovery.values()) * SPEC.dt:.2f} s of sim time")
    assert total == 0, dict(unsafe)
    assert set(recovery) == set(KINDS)
    assert max(recovery.values()) <= MAX_RECOVERY_STEPS, recovery
