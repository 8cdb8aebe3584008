"""The planner node's decisions without ROS (control/planner_session.py): lock-step holds a
step while nothing subscribes the command and answers it once someone does, answers each stamp
once, the watchdog waits for the first latent and then answers a step missing its latent with
the safe command; realtime answers old odometry and a stale loop with the safe command, the
stale diagnostics once per spell."""

from __future__ import annotations

import numpy as np
from adnode_ros.control.mppi import MPPISettings
from adnode_ros.control.planner_core import SOURCE_SAFE, PlannerNodeSettings
from adnode_ros.control.planner_session import PlannerSession
from adnode_ros.control.tasks import make_critic
from adnode_ros.dynamics import create_model

STEP_NS = 40_000_000
STATE = np.array([0.2, -0.1, 0.5, 0.1, 0.05, 0.0])
MODEL = create_model("diffdrive", "adnode_p2")
Z = np.zeros(MODEL.nz)


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def session(mode: str, heard: list[bool], clock: Clock) -> PlannerSession:
    mppi = MPPISettings.preset("diffdrive_goal", num_samples=16, horizon=3)
    return PlannerSession(PlannerNodeSettings(mode=mode, model_path="x"), mppi, MODEL,
                          make_critic(mppi, "goal", (0.0, 0.0)), lambda: heard[0], clock)


def test_lockstep_holds_a_step_until_the_command_is_heard_and_answers_it_once():
    heard, clock = [False], Clock()
    s = session("lockstep", heard, clock)
    assert s.odometry(0, STATE, 0) == []
    assert s.latent(0, Z, True) == []                       # matched, but nobody listens
    assert s.counts["held_no_subscriber"] == 1
    heard[0] = True
    answers = s.odometry(0, STATE, 0)                       # the bridge re-publishes the step
    assert [a.stamp_ns for a in answers] == [0] and answers[0].diagnostics["stamp_ns"] == 0
    assert s.odometry(0, STATE, 0) == [] and s.matcher.ignored == 1   # answered: ignored
    assert all(np.all(np.isfinite(a.command.action)) for a in answers)


def test_the_watchdog_waits_for_the_first_latent_then_answers_a_missing_one_safely():
    heard, clock = [True], Clock()
    s = session("lockstep", heard, clock)
    s.odometry(STEP_NS, STATE, 0)
    clock.now = 10.0
    assert s.watchdog() == []                               # no latent seen yet: not armed
    s.latent(0, None, False, "wrong size")                  # a latent was seen (unusable)
    clock.now = 20.0
    answers = s.watchdog()
    assert [a.stamp_ns for a in answers] == [STEP_NS]
    assert answers[0].command.source == SOURCE_SAFE and "no latent" in answers[0].command.reason
    assert s.counts["watchdog"] == 1 and s.last_note.startswith("watchdog")


def test_realtime_answers_old_odometry_and_a_stale_loop_with_the_safe_command():
    heard, clock = [False], Clock()      # realtime does not hold for subscribers
    s = session("realtime", heard, clock)
    old = s.odometry(0, STATE, now_ns=int(1e9))
    assert old[0].command.source == SOURCE_SAFE and "s old" in old[0].command.reason
    assert s.staleness(int(1.1e9))[0].diagnostics is not None      # first stale tick
    assert s.staleness(int(1.2e9))[0].diagnostics is None          # same spell: command only
    assert s.counts["stale_ticks"] == 2
    assert s.odometry(int(1.25e9), STATE, now_ns=int(1.25e9)) == []   # waits for its latent
    fresh = s.latent(int(1.25e9), Z, True)
    assert [a.stamp_ns for a in fresh] == [int(1.25e9)] and fresh[0].command.source != SOURCE_SAFE
    assert s.staleness(int(1.3e9)) == []                            # fresh again
