"""What the ``mppi_planner`` node decides per message, without ROS (the node only adapts
messages; as sim/session.py is to ``sim_bridge``):

* lock-step: a command only for a step not yet answered, once its odometry and latent are
  matched (:class:`~adnode_ros.control.planner_core.StepMatcher`); a watchdog on the wall clock
  answers a step whose odometry or latent is still missing after 2·``lockstep_wait_s`` with the
  safe command, once the first latent has arrived (a node still loading is not a fault); no
  step is answered while nothing subscribes the command (the bridge re-publishes the step until
  someone does; a command sent earlier would be lost and the loop would stall);
* realtime: one command per odometry message; odometry older than ``odom_timeout_s`` on the
  node clock, and a newest answered stamp that old (checked at the control rate), get the safe
  command;
* rejected inputs (NaN/Inf, not a unit quaternion, an unusable latent) get the safe command
  for their stamp; counters, the last note, and the compute and odometry → command timings of
  the last :data:`~adnode_ros.stamps.TIMING_WINDOW` steps for the diagnostics.
"""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from adnode_ros.control.mppi import Critic, MPPISettings
from adnode_ros.control.mppi.motion_model import StepModel
from adnode_ros.control.planner_core import (
    SOURCE_PLAN,
    SOURCE_SAFE,
    Command,
    MissedStep,
    PlannerCore,
    PlannerNodeSettings,
    ReadyStep,
    StepMatcher,
)
from adnode_ros.robots.registry import get_robot
from adnode_ros.stamps import NS_PER_S, StalenessWatchdog, TimingWindow

#: Seconds between repeats of the same log line.
LOG_THROTTLE_S = 5.0


@dataclass(frozen=True)
class Answer:
    """A command to publish: for step ``stamp_ns`` (or, stale, the node clock's now), with
    the per-step diagnostics values (None: none to publish)."""

    stamp_ns: int
    command: Command
    diagnostics: dict[str, Any] | None


class _StdLog:
    """The ``log`` of a session outside a node: Python logging, without throttling."""

    def __init__(self) -> None:
        self._log = logging.getLogger("adnode_ros.planner")

    def info(self, msg: str, **_: Any) -> None:
        self._log.info(msg)

    def warn(self, msg: str, **_: Any) -> None:
        self._log.warning(msg)


class PlannerSession:
    """The planner node's decisions (module docstring).

    Args:
        command_heard: whether the command topic has a subscriber now.
        wall_s: the steady wall clock, s.
        log: ``info`` / ``warn`` taking ``throttle_duration_sec`` (an rclpy logger).
    """

    def __init__(self, settings: PlannerNodeSettings, mppi: MPPISettings, model: StepModel,
                 critic: Critic, command_heard: Callable[[], bool],
                 wall_s: Callable[[], float], log: Any = None) -> None:
        self.settings = settings
        self.core = PlannerCore(mppi, model, critic, settings.warmup_seed,
                                settings.explore_prob, settings.max_odom_jump_m)
        self.lockstep = settings.mode == "lockstep"
        self.matcher = StepMatcher(settings.watchdog_s if self.lockstep else None)
        self.command_heard = command_heard
        self.command_topic = get_robot(mppi.robot).command_topic
        self.wall_s = wall_s
        self.log = log or _StdLog()
        self.counts: Counter[str] = Counter()
        #: Messages received per input (odom, latent, goal, plan).
        self.received: Counter[str] = Counter()
        self.last_note = ""
        self.compute_s = TimingWindow("compute")
        self.odom_to_cmd_s = TimingWindow("odom_to_cmd")
        self._odom_wall_s: dict[int, float] = {}
        #: Realtime staleness: the newest answered odometry stamp against odom_timeout_s.
        self.fresh = StalenessWatchdog(settings.odom_timeout_s)
        self._stale = False
        self.latent_seen = False

    # -- inputs -----------------------------------------------------------------------------
    def odometry(self, stamp_ns: int, state: np.ndarray | None, now_ns: int,
                 rejected: tuple[str, str] | None = None) -> list[Answer]:
        """Odometry of ``stamp_ns``: its state, or ``rejected`` = (counter key, why)."""
        if not self.matcher.is_open(stamp_ns):
            self.matcher.ignored += 1
            return []
        self._odom_wall_s[stamp_ns] = self.wall_s()
        if rejected is not None:
            self.counts[rejected[0]] += 1
            return self._answer(stamp_ns, self.core.safe(stamp_ns, rejected[1]))
        if not self.lockstep:
            age_s = (now_ns - stamp_ns) / NS_PER_S
            if age_s > self.settings.odom_timeout_s:
                return self._answer(stamp_ns, self.core.safe(
                    stamp_ns, f"odometry is {age_s:.3f} s old (odom_timeout_s "
                    f"{self.settings.odom_timeout_s})"))
        return self._plan(self.matcher.odometry(stamp_ns, state, self.wall_s()))

    def latent(self, stamp_ns: int, z: np.ndarray | None, complete: bool,
               problem: str = "") -> list[Answer]:
        """The latent of ``stamp_ns`` (``z`` None: unusable, ``problem`` says why)."""
        self.latent_seen = True
        if not self.matcher.is_open(stamp_ns):
            self.matcher.ignored += 1
            return []
        if z is None:
            return self._answer(stamp_ns, self.core.safe(stamp_ns, f"unusable latent: {problem}"))
        return self._plan(self.matcher.latent(stamp_ns, z, complete, self.wall_s()))

    def clock(self, stamp_ns: int) -> None:
        """A /clock tick: the step ``stamp_ns`` exists (the watchdog's start)."""
        self.matcher.heard(stamp_ns, self.wall_s())

    def invalid_stamp(self) -> None:
        self.counts["invalid_stamps"] += 1

    def task_rejected(self) -> None:
        self.counts["rejected_tasks"] += 1

    # -- timers -----------------------------------------------------------------------------
    def watchdog(self) -> list[Answer]:
        """Lock-step: the safe command for a step that has waited too long."""
        if not self.latent_seen:
            self.log.info("waiting for the first /robot/latent before arming the watchdog",
                          throttle_duration_sec=LOG_THROTTLE_S)
            return []
        missed: MissedStep | None = self.matcher.expired(self.wall_s())
        if missed is None:
            return []
        self.counts["watchdog"] += 1
        return self._answer(missed.stamp_ns, self.core.safe(
            missed.stamp_ns, f"watchdog: no {missed.missing} for stamp {missed.stamp_ns} ns "
            f"after {self.settings.watchdog_s:.2f} s"))

    def staleness(self, now_ns: int) -> list[Answer]:
        """Realtime: the safe command while the newest answered odometry is too old (its
        diagnostics once per stale spell)."""
        if not self.fresh.stale(now_ns):
            return []
        age_s = self.fresh.age_s(now_ns)
        self.counts["stale_ticks"] += 1
        command = self.core.safe(None, f"odometry stale: newest answered stamp is {age_s:.3f} s "
                                 f"old (odom_timeout_s {self.settings.odom_timeout_s})")
        first, self._stale = not self._stale, True
        self._count(command, now_ns)
        return [Answer(now_ns, command, self._step_values(now_ns, command) if first else None)]

    # -- answers ----------------------------------------------------------------------------
    def _unheard(self) -> bool:
        if not self.lockstep or self.command_heard():
            return False
        self.counts["held_no_subscriber"] += 1
        self.log.info(f"holding the step: nothing subscribes {self.command_topic} yet",
                      throttle_duration_sec=LOG_THROTTLE_S)
        return True

    def _plan(self, step: ReadyStep | None) -> list[Answer]:
        if step is None or self._unheard():   # held before planning, not after
            return []
        s = self.settings   # every rollouts_every-th planned step keeps rollouts to publish
        wanted = s.publish_rollouts and self.counts[SOURCE_PLAN] % s.rollouts_every == 0
        self.core.mppi.keep_rollouts = s.rollouts_count if wanted else 0
        return self._answer(step.stamp_ns, self.core.command(
            step.stamp_ns, step.state, step.z, step.history_complete))

    def _answer(self, stamp: int, command: Command) -> list[Answer]:
        if command.source == SOURCE_SAFE and self._unheard():
            return []
        self.matcher.answer(stamp)
        self.fresh.heard(stamp)
        self._stale = False
        self._count(command, stamp)
        arrived = self._odom_wall_s.pop(stamp, None)
        for old in [k for k in self._odom_wall_s if k < stamp]:
            del self._odom_wall_s[old]
        if arrived is not None:
            self.odom_to_cmd_s.add(self.wall_s() - arrived)
        if command.source != SOURCE_SAFE:
            self.compute_s.add(command.compute_s)
        return [Answer(stamp, command, self._step_values(stamp, command))]

    def _count(self, command: Command, stamp: int) -> None:
        self.counts[command.source] += 1
        if command.source == SOURCE_SAFE:
            self.last_note = command.reason
            self.log.warn(f"safe command at {stamp} ns: {command.reason}",
                          throttle_duration_sec=LOG_THROTTLE_S)

    def _step_values(self, stamp: int, command: Command) -> dict[str, Any]:
        values = {"stamp_ns": stamp, "source": command.source,
                  "compute_ms": f"{1e3 * command.compute_s:.2f}",
                  "action": np.round(command.action, 4).tolist()}
        if self.odom_to_cmd_s.samples:
            values["odom_to_cmd_ms"] = f"{1e3 * self.odom_to_cmd_s.samples[-1]:.2f}"
        if command.effective_samples is not None:
            values["effective_samples"] = f"{command.effective_samples:.1f}"
        return values

    def summary(self) -> dict[str, Any]:
        """The 1 Hz diagnostics values: counters, inputs received, timings."""
        values: dict[str, Any] = dict(
            self.counts, ignored=self.matcher.ignored, superseded=self.matcher.superseded,
            mode=self.settings.mode, odom_jumps=self.core.jumps.flagged,
            **{f"received_{k}": n for k, n in self.received.items()},
            episodes=self.core.episodes.episodes, last_note=self.last_note)
        values.update(self.compute_s.values(), **self.odom_to_cmd_s.values())
        return values
