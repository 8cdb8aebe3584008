"""The MPPI planner node's logic without ROS: tasks, one command per step, and the lock-step
matching of odometry with latents (docs/architecture.md, "Lock-step" and "Realtime").

* :class:`PlannerNodeSettings`: what the ``mppi_planner`` node adds to :class:`MPPISettings`.
* the tasks and their costs: control/tasks.py.
* :class:`PlannerCore`: one command per control step from (stamp, state, z, history complete):
  warm-up actions while the history is incomplete, MPPI otherwise, the safe action on NaN/Inf
  inputs and on a position jump no robot can make within an episode (a tracker glitch, a
  teleport: :class:`JumpGuard`); a stamp gap > 3·dt clears the warm start and reseeds the warm-up
  actions. Every command is finite and within the action bounds.
* :func:`check_goal`: a goal or path must be finite and inside ±``goal_limit_m`` (the arena).
* :class:`StepMatcher`: pairs odometry and latent by stamp, answers each stamp at most once and,
  in lock-step, says when a step has waited longer than the watchdog (wall clock).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from adnode_ros.control.episodes import EpisodeTracker
from adnode_ros.control.history import WarmupActions
from adnode_ros.control.mppi import (
    MPPI,
    Critic,
    DynamicsMotionModel,
    MotionModel,
    MPPISettings,
    PlanResult,
    plan_batch,
)
from adnode_ros.control.mppi.motion_model import StepModel
from adnode_ros.control.tasks import GOAL_SIZES, TASK_ROBOTS
from adnode_ros.robots.registry import get_robot
from adnode_ros.settings import setting

MODES = ("lockstep", "realtime")
#: Second word of the exploration generator's seed (the warm-up stream has its own).
EXPLORE_STREAM = 0xE8F1
#: Command sources, as diagnostics report them.
SOURCE_PLAN, SOURCE_WARMUP, SOURCE_EXPLORE, SOURCE_SAFE = "plan", "warmup", "explore", "safe"


@dataclass(frozen=True)
class PlannerNodeSettings:
    """Parameters of the ``mppi_planner`` node besides the MPPI settings."""

    mode: str = setting("lockstep", "lockstep (one command per odometry stamp, watchdog on the "
                        "wall clock) | realtime (staleness timer on the node clock)")
    model_path: str = setting("", "checkpoint directory of the dynamics model "
                              "(models/<robot>/<kind>)")
    task: str = setting("goal", "goal | stadium | sphero_circle | hover | circle | msd_goal "
                        "(/goal_pose and /plan replace it at run time)")
    goal: tuple[float, ...] = setting((), "task goal: goal [x, y] m, hover [x, y, z] m, msd_goal "
                                      "[x] m; empty = the origin")
    lockstep_wait_s: float = setting(1.0, "the bridge's lock-step re-publish period, wall s; "
                                     "the watchdog fires after twice this")
    odom_timeout_s: float = setting(0.2, "realtime: odometry older than this on the node clock "
                                    "(sim time with use_sim_time) is stale, s")
    threads: int = setting(1, "torch intra-op threads")
    warmup_seed: int = setting(0, "seed of the first episode's warm-up actions; episode e uses "
                               "warmup_seed + e (as the bridge seeds its episodes)")
    explore_prob: float = setting(0.0, "online learning: probability of a random (warm-up "
                                  "style) action instead of the planned one")
    publish_planned_path: bool = setting(True, "publish /robot/planned_path each planned step")
    publish_rollouts: bool = setting(False, "publish a subset of MPPI's sampled rollouts, "
                                     "coloured by cost, as visualization_msgs/MarkerArray on "
                                     "/mppi/rollouts (RViz, the live view)")
    rollouts_count: int = setting(32, "rollouts per /mppi/rollouts message (the first K "
                                  "samples of the step; at most num_samples)")
    rollouts_every: int = setting(5, "publish /mppi/rollouts every this many planned steps "
                                  "(5 = 5 Hz on the diff-drive's 25 Hz loop)")
    max_odom_jump_m: float = setting(
        0.25, "odometry whose position moved more than this from both the previous odometry "
        "and the last one planned on, within an episode (stamps <= 3·dt apart), is a glitch: "
        "the safe command; m (0 = no check)")
    goal_limit_m: float = setting(
        1.0, "a goal or path point (the goal parameter, /goal_pose, /plan) with a coordinate "
        "beyond ±goal_limit_m is rejected and the task kept; m (the diff-drive arena is ±1 m)")

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode must be lockstep or realtime, got {self.mode!r}")
        if self.task not in TASK_ROBOTS:
            raise ValueError(f"task must be one of {', '.join(TASK_ROBOTS)}, got {self.task!r}")
        size = GOAL_SIZES[self.task]
        if self.goal and len(self.goal) != size:
            raise ValueError(f"task {self.task} takes a goal of {size} values, got {self.goal}")
        if self.lockstep_wait_s <= 0.0 or self.odom_timeout_s <= 0.0:
            raise ValueError("lockstep_wait_s and odom_timeout_s must be > 0")
        if self.threads < 1:
            raise ValueError(f"threads must be >= 1, got {self.threads}")
        if self.rollouts_count < 1 or self.rollouts_every < 1:
            raise ValueError(f"rollouts_count and rollouts_every must be >= 1, got "
                             f"{self.rollouts_count} and {self.rollouts_every}")
        if not 0.0 <= self.explore_prob <= 1.0:
            raise ValueError(f"explore_prob must be in [0, 1], got {self.explore_prob}")
        if self.max_odom_jump_m < 0.0 or not self.goal_limit_m > 0.0:
            raise ValueError(f"max_odom_jump_m must be >= 0 and goal_limit_m > 0, got "
                             f"{self.max_odom_jump_m} and {self.goal_limit_m}")
        check_goal(self.goal_values(), self.goal_limit_m, "parameter goal")

    @property
    def watchdog_s(self) -> float:
        """Lock-step watchdog: 2·lockstep_wait_s (wall s)."""
        return 2.0 * self.lockstep_wait_s

    def goal_values(self) -> tuple[float, ...]:
        """The goal of the task (zeros when ``goal`` is empty)."""
        return self.goal or (0.0,) * GOAL_SIZES[self.task]


def check_goal(points: Sequence[float] | np.ndarray, limit_m: float, what: str) -> None:
    """ValueError unless every coordinate of ``points`` (a goal [k] or path points [P, 2], m) is
    finite and within ±``limit_m``."""
    p = np.asarray(points, dtype=float)
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{what} {p.tolist()} is not finite")
    if p.size and np.max(np.abs(p)) > limit_m:
        raise ValueError(f"{what} {np.round(p, 3).tolist()} lies outside the arena "
                         f"(|coordinate| <= goal_limit_m = {limit_m} m)")


@dataclass(frozen=True)
class Command:
    """One step's command.

    Attributes:
        action: [nu], finite and within the bounds.
        source: plan | warmup | explore | safe.
        reason: why the safe action was chosen (empty otherwise).
        trajectory: MPPI's predicted states [H+1, nx] for a planned step, else None.
        compute_s: wall time spent computing it, s.
        effective_samples: MPPI's effective sample size 1 / Σ w² of a planned step (1…N;
            how many samples the update averaged over), else None.
        rollouts, rollout_costs: the sampled rollouts [K, H+1, nx] and their costs [K] a
            planned step kept (``MPPI.keep_rollouts``), else None.
    """

    action: np.ndarray
    source: str
    reason: str = ""
    trajectory: np.ndarray | None = None
    compute_s: float = 0.0
    effective_samples: float | None = None
    rollouts: np.ndarray | None = None
    rollout_costs: np.ndarray | None = None


class JumpGuard:
    """Flags odometry whose position jumped further than any robot moves in one episode.

    A position is plausible when it lies within ``max_jump_m`` of the previous odometry or of
    the last plausible one, both of the current episode: a single outlier (and only it) is
    flagged, a real relocation only on its first message.

    Args:
        spec: the robot (``state_to_odom`` gives the position [3], m).
        max_jump_m: the largest plausible position change, m; 0 disables the guard.
    """

    def __init__(self, spec, max_jump_m: float) -> None:
        self.spec = spec
        self.max_jump_m = max_jump_m
        self._previous: np.ndarray | None = None
        self._plausible: np.ndarray | None = None
        self.flagged = 0

    def reset(self) -> None:
        """A new episode: nothing to compare with."""
        self._previous = self._plausible = None

    def check(self, state: np.ndarray) -> str:
        """Take a finite state [nx]; the reason it is implausible, or "" when it is not."""
        pos = np.asarray(self.spec.state_to_odom(state)[0], dtype=float)
        refs = [r for r in (self._previous, self._plausible) if r is not None]
        self._previous = pos
        jumps = [float(np.linalg.norm(pos - r)) for r in refs]
        if self.max_jump_m and jumps and min(jumps) > self.max_jump_m:
            self.flagged += 1
            return (f"odometry position jumped {min(jumps):.3f} m within the episode "
                    f"(max_odom_jump_m {self.max_jump_m})")
        self._plausible = pos
        return ""


class PlannerCore:
    """MPPI on a dynamics model, one command per control step (module docstring).

    Args:
        settings: the MPPI settings (robot, horizon, σ, bounds, seed, device, dtype, weights).
        model: anything with ``step(state [B, nx], action [B, nu], z [B, nz])``.
        critic: the task's cost (control/tasks.make_critic).
        warmup_seed: seed of episode 0's warm-up actions (episode e: warmup_seed + e).
        explore_prob: probability of an exploration action instead of the planned one.
        max_odom_jump_m: :class:`JumpGuard`'s limit, m (0: no check).
        motion: a motion model to plan on instead of ``model`` (an analytic or oracle model
            with no latent: ``model`` None, z None).
    """

    def __init__(self, settings: MPPISettings, model: StepModel | None, critic: Critic,
                 warmup_seed: int = 0, explore_prob: float = 0.0,
                 max_odom_jump_m: float = 0.0, motion: MotionModel | None = None) -> None:
        self.settings = settings
        self.spec = get_robot(settings.robot)
        self.mppi = MPPI(settings, motion if motion is not None else DynamicsMotionModel(model),
                         critic)
        self.low, self.high = (np.asarray(b, dtype=float) for b in settings.bounds)
        self.safe_action = np.clip(np.asarray(self.spec.safe_action, dtype=float),
                                   self.low, self.high)
        self.warmup = WarmupActions(self.safe_action, settings.noise_sigma, self.low, self.high,
                                    warmup_seed)
        self.warmup_seed = warmup_seed
        self.explore_prob = explore_prob
        self.episodes = EpisodeTracker(self.spec.dt)
        self.jumps = JumpGuard(self.spec, max_odom_jump_m)
        self._explore_rng = np.random.default_rng([warmup_seed, EXPLORE_STREAM])
        self._explore = WarmupActions(self.safe_action, settings.noise_sigma, self.low,
                                      self.high, warmup_seed + EXPLORE_STREAM)
        self._episode_seed: int | None = None

    def set_critic(self, critic: Critic) -> None:
        """A new task (goal or path): replace the cost and clear the warm start."""
        self.mppi.critic = critic
        self.mppi.reset()

    def seed_next_episode(self, seed: int) -> None:
        """The next episode (the next stamp a gap of > 3·dt away) draws its MPPI noise and
        warm-up actions from ``seed`` (the evaluation's per-episode seed) instead of
        ``settings.seed`` + e and ``warmup_seed`` + e."""
        self._episode_seed = seed

    def _observe(self, stamp_ns: int) -> None:
        if self.episodes.observe(stamp_ns):
            e = self.episodes.episode
            seeds = (self.settings.seed + e, self.warmup_seed + e) \
                if self._episode_seed is None else (self._episode_seed, self._episode_seed)
            self._episode_seed = None
            self.mppi.reset(seed=seeds[0])
            self.warmup.reset(seeds[1])
            self.jumps.reset()

    def safe(self, stamp_ns: int | None, reason: str) -> Command:
        """The safe command (zero velocity / u_f = 0 with zero rates), for step ``stamp_ns``
        (None: not tied to a step, e.g. a staleness timer)."""
        if stamp_ns is not None:
            self._observe(stamp_ns)
        return Command(self.safe_action.copy(), SOURCE_SAFE, reason)

    def command(self, stamp_ns: int, state: np.ndarray, z: np.ndarray | None,
                history_complete: bool) -> Command:
        """The command for the step stamped ``stamp_ns`` (ns) in ``state`` [nx] with the latent
        ``z`` [nz] (ignored, and warm-up actions emitted, while ``history_complete`` is false;
        None for a motion model without a latent)."""
        step = self.prepare(stamp_ns, state, z, history_complete)
        if isinstance(step, Command):
            return step
        return plan_steps([self], [step])[0]

    def prepare(self, stamp_ns: int, state: np.ndarray, z: np.ndarray | None,
                history_complete: bool) -> Command | PlanStep:
        """:meth:`command` up to the MPPI call: the command when no planning is needed (the
        guards, warm-up, exploration), else the :class:`PlanStep` that :func:`plan_steps`
        plans (alone or batched with other cores' steps)."""
        start = time.perf_counter()
        self._observe(stamp_ns)
        state = np.asarray(state, dtype=float)
        if state.shape != (self.spec.nx,) or not np.all(np.isfinite(state)):
            return self.safe(None, f"odometry is not a finite state [{self.spec.nx}]: "
                             f"{state.tolist()}")
        if z is not None:
            z = np.asarray(z, dtype=float)
            if not np.all(np.isfinite(z)):
                return self.safe(None, f"latent is not finite: {z.tolist()}")
        if jump := self.jumps.check(state):
            return self.safe(None, jump)
        if not history_complete:
            return Command(self.warmup.next(), SOURCE_WARMUP,
                           compute_s=time.perf_counter() - start)
        if self.explore_prob and self._explore_rng.random() < self.explore_prob:
            return Command(self._explore.next(), SOURCE_EXPLORE,
                           compute_s=time.perf_counter() - start)
        return PlanStep(state, z, self.episodes.time_s(stamp_ns), start)

    def finish(self, step: PlanStep, result: PlanResult | ValueError) -> Command:
        """The command from MPPI's ``result`` for ``step`` (or the safe one when planning
        failed or produced a non-finite action)."""
        if isinstance(result, ValueError):  # e.g. a latent of the wrong size for the model
            return self.safe(None, f"planning failed: {result}")
        action = result.action.detach().cpu().double().numpy()
        if not np.all(np.isfinite(action)):
            return self.safe(None, "the planner produced a non-finite action")
        kept = {} if result.rollouts is None else {
            "rollouts": result.rollouts.detach().cpu().double().numpy(),
            "rollout_costs": result.rollout_costs.detach().cpu().double().numpy()}
        return Command(np.clip(action, self.low, self.high), SOURCE_PLAN,
                       trajectory=result.trajectory.detach().cpu().double().numpy(),
                       compute_s=time.perf_counter() - step.started_s,
                       effective_samples=float(result.effective_samples), **kept)


@dataclass(frozen=True)
class PlanStep:
    """A step that needs MPPI (:meth:`PlannerCore.prepare`): the checked state [nx], latent
    [nz] (None without one), the time since the episode start (s) and when the step began
    (``time.perf_counter``)."""

    state: np.ndarray
    z: np.ndarray | None
    time_s: float
    started_s: float


def plan_steps(cores: Sequence[PlannerCore], steps: Sequence[PlanStep]) -> list[Command]:
    """The commands of ``steps`` (``steps[i]`` prepared by ``cores[i]``): one MPPI step each,
    as one batched MPPI call (``mppi.plan_batch``) when there are several. The cores must plan
    on one motion model with equal settings (B episodes of one cell). A planning error of the
    batch (e.g. a latent of the wrong size) is retried core by core, so each step gets its own
    command or safe action."""
    core = cores[0]
    dtype, device = core.mppi.dtype, core.mppi.device
    try:   # (latents of different sizes cannot be stacked: each core on its own then)
        states = torch.as_tensor(np.stack([s.state for s in steps]), dtype=dtype,
                                 device=device)
        zs = None if steps[0].z is None else torch.as_tensor(
            np.stack([s.z for s in steps]), dtype=dtype, device=device)
        results: list[PlanResult | ValueError] = plan_batch(
            [c.mppi for c in cores], states, zs, [s.time_s for s in steps])
    except ValueError as exc:
        if len(steps) == 1:
            results = [exc]
        else:
            return [plan_steps([c], [s])[0] for c, s in zip(cores, steps, strict=True)]
    return [c.finish(s, r) for c, s, r in zip(cores, steps, results, strict=True)]


@dataclass(frozen=True)
class ReadyStep:
    """A step whose odometry and latent have both arrived (same stamp, ns)."""

    stamp_ns: int
    state: np.ndarray
    z: np.ndarray
    history_complete: bool


@dataclass(frozen=True)
class MissedStep:
    """A step the watchdog gives up on: its stamp (ns) and what never arrived."""

    stamp_ns: int
    missing: str


@dataclass
class _Pending:
    stamp_ns: int
    heard_s: float
    state: np.ndarray | None = None
    latent: tuple[np.ndarray, bool] | None = None


class StepMatcher:
    """Matches odometry and latent by stamp and answers each stamp at most once.

    A stamp is open until it is answered (:meth:`answer`); a message for an answered stamp, or
    for one older than the newest answered stamp, is ignored. Hearing of a newer stamp drops an
    older open one (superseded: a command for it would reach the wrong step).

    Args:
        watchdog_s: wall seconds after which an open step is missed (lock-step), or None.
    """

    def __init__(self, watchdog_s: float | None) -> None:
        self.watchdog_s = watchdog_s
        self.answered_ns: int | None = None
        self.ignored = 0
        self.superseded = 0
        self._pending: _Pending | None = None

    def is_open(self, stamp_ns: int) -> bool:
        """Whether ``stamp_ns`` has not been answered (nor overtaken by an answered stamp)."""
        return self.answered_ns is None or stamp_ns > self.answered_ns

    def _slot(self, stamp_ns: int, now_s: float) -> _Pending | None:
        if not self.is_open(stamp_ns):
            self.ignored += 1
            return None
        p = self._pending
        if p is not None and stamp_ns < p.stamp_ns:
            self.ignored += 1   # older than the step being waited for
            return None
        if p is None or stamp_ns > p.stamp_ns:
            if p is not None:
                self.superseded += 1
            p = self._pending = _Pending(stamp_ns, now_s)
        return p

    def _ready(self, p: _Pending) -> ReadyStep | None:
        if p.state is None or p.latent is None:
            return None
        return ReadyStep(p.stamp_ns, p.state, *p.latent)

    def heard(self, stamp_ns: int, now_s: float) -> None:
        """A step exists (its /clock was heard) though nothing else of it may have arrived."""
        self._slot(stamp_ns, now_s)

    def odometry(self, stamp_ns: int, state: np.ndarray, now_s: float) -> ReadyStep | None:
        """Odometry for ``stamp_ns``: the step if its latent is already there."""
        p = self._slot(stamp_ns, now_s)
        if p is None:
            return None
        p.state = np.asarray(state, dtype=float)
        return self._ready(p)

    def latent(self, stamp_ns: int, z: np.ndarray, history_complete: bool,
               now_s: float) -> ReadyStep | None:
        """The latent for ``stamp_ns``: the step if its odometry is already there."""
        p = self._slot(stamp_ns, now_s)
        if p is None:
            return None
        p.latent = (np.asarray(z, dtype=float), history_complete)
        return self._ready(p)

    def answer(self, stamp_ns: int) -> None:
        """Mark ``stamp_ns`` answered (a command was published for it)."""
        self.answered_ns = stamp_ns if self.answered_ns is None \
            else max(self.answered_ns, stamp_ns)
        if self._pending is not None and self._pending.stamp_ns <= stamp_ns:
            self._pending = None

    def expired(self, now_s: float) -> MissedStep | None:
        """The open step that has waited longer than the watchdog (None in realtime)."""
        p = self._pending
        if self.watchdog_s is None or p is None or now_s - p.heard_s < self.watchdog_s:
            return None
        missing = [name for name, v in (("odometry", p.state), ("latent", p.latent))
                   if v is None]
        return MissedStep(p.stamp_ns, " and ".join(missing))

