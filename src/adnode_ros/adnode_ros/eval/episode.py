"""One closed-loop episode without ROS: simulator + latent + the planner node's loop + the
task's metrics.

The planning is the graph's: :class:`~adnode_ros.control.planner_core.PlannerCore`, the core
of the ``mppi_planner`` node, with its guards (a NaN/Inf state or latent, or a position jump,
gets the safe command) on stamps k·dt from the episode's start (episodes follow each other on
one stamp axis with a gap, as in the graph). Per episode (seed s): the simulator is reset with
s at the scenario's start state for s (and, for a per-seed layout, field s mod n), the core's
MPPI noise and warm-up actions are seeded by s and the history is cleared. Per control step k:

1. the latent node's core (:class:`~adnode_ros.control.latent_core.LatentCore`) gets the
   step's state and environment factors (the bridge's ``/sim/env_factors``; only a privileged
   kind reads them) and answers z̃ as it does in the graph: ``model.latent`` of the last M
   pairs (zeros before M came), of e_k, or of e₀ once per episode (the fixed NODE), or g(ê) of
   an ``estimator`` (online form (b)) while planning;
2. while the latent core says the history is incomplete (fewer than the model's M pairs
   precede the step, as the graph's planner hears it in each latent): the core's warm-up
   action (nominal + N(0, σ_MPPI), clipped; :class:`~adnode_ros.control.history.WarmupActions`),
   the same for every model of a seed, privileged ones included; else the planner core plans
   (MPPI at t = the step's time since the episode start);
3. the action is applied and given to the latent core (as ``/cmd_applied``), and the new
   ground-truth state is fed to the estimator (if any) and the task monitor, which may end the
   episode (goal reached, lap finished); otherwise it ends at the step limit (warm-up steps
   count toward it).

A plain :class:`~adnode_ros.control.mppi.MotionModel` (an analytic or oracle model with no
latent) can stand in for a learned model: it gets z = None and the same warm-up (the robot's
M steps; no latent core counts pairs for it).

The episode loop is written once, :func:`run_episodes`: B slots (runners) each running one
episode at a time, their latents computed in one batched call when the slots share a
:class:`~adnode_ros.control.latent_core.LatentBatch` and their planned steps in one batched
MPPI step (``plan_steps``). A serial run is one slot (:meth:`EpisodeRunner.run`); the batched
evaluation (eval/batch.py) and Table 4's in-process loop (eval/sphero_loop.py) use the same
loop.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np
import torch

from adnode_ros.control.latent_core import Latent, LatentBatch, LatentCore
from adnode_ros.control.mppi import MotionModel, MPPISettings
from adnode_ros.control.planner_core import (
    SOURCE_EXPLORE,
    Command,
    PlannerCore,
    PlannerNodeSettings,
    PlanStep,
    plan_steps,
)
from adnode_ros.control.tasks import make_critic
from adnode_ros.dynamics import DynamicsModel
from adnode_ros.eval.metrics import (
    GoalMonitor,
    Monitor,
    MSDMonitor,
    PathMonitor,
    QuadrotorMonitor,
)
from adnode_ros.eval.scenario import Scenario
from adnode_ros.robots.registry import get_robot
from adnode_ros.sim.base import Simulator
from adnode_ros.stamps import EPISODE_GAP_STEPS
from adnode_ros.training.online.env_estimator import EnvEstimator

#: Name recorded for a plain motion model without a ``kind``.
ANALYTIC_MODEL = "analytic"
#: The planner node's defaults: the evaluation applies the same guards.
GRAPH_PLANNER = PlannerNodeSettings()


@dataclass(frozen=True)
class EpisodeResult:
    """One episode's outcome.

    Attributes:
        scenario, model, seed: what ran.  steps: control steps applied (warm-up included).
        wall_s: wall-clock time of the episode (s).  metrics: the task monitor's result.
        states: ground truth [steps+1, nx] and actions [steps, nu], when recorded.
        effective_samples: MPPI's effective sample size of each planned step, when recorded.
    """

    scenario: str
    model: str
    seed: int
    steps: int
    wall_s: float
    metrics: dict[str, Any]
    states: np.ndarray | None = None
    actions: np.ndarray | None = None
    effective_samples: np.ndarray | None = None

    def record(self) -> dict[str, Any]:
        """A JSON-able dict (no trajectory)."""
        return {"scenario": self.scenario, "model": self.model, "seed": self.seed,
                "steps": self.steps, "wall_s": round(self.wall_s, 4), **self.metrics}


class EpisodeHook(Protocol):
    """What online learning plugs into :meth:`EpisodeRunner.run` (the runner is unchanged
    without one)."""

    def explore(self, step: int) -> np.ndarray | None:
        """An exploration action [nu] to apply instead of planning at ``step`` (after the
        warm-up), or None to plan."""
        ...

    def observe(self, step: int, history: np.ndarray | None, state: np.ndarray,
                action: np.ndarray, next_state: np.ndarray, env: np.ndarray) -> None:
        """The transition of ``step``: the M pairs before it [M, nx+nu] (None while the
        history is incomplete), x_k [nx], u_k [nu], x_{k+1} [nx] and e_k [ne] (the simulator's
        factors at x_k). Runs with gradients enabled (an update may train here)."""
        ...


class EpisodeRunner:
    """Runs episodes of one scenario with one model (module docstring).

    Args:
        scenario: the experiment.
        model: a learned :class:`DynamicsModel` (set to eval mode here) or a plain motion
            model (no latent).
        settings: the planner settings; default the scenario's params file.
        step_limit: override of ``scenario.step_limit`` (e.g. ``--quick``).
        sim: a simulator to reuse; default one built for the scenario.
        estimator: online form (b)'s per-step estimate of the factors on ``model`` (restarted
            from its prior each episode, fed every transition, its g(ê) the planner's latent).
        rollout: the motion model the planner core rolls ``model`` out on (default its own;
            the runners of a batch share one, eval/batch.py).
        latent_encode: the latent core's ``encode`` (default its own; a batch defers to one
            batched call).
    """

    def __init__(self, scenario: Scenario, model: DynamicsModel | MotionModel,
                 settings: MPPISettings | None = None, step_limit: int | None = None,
                 sim: Simulator | None = None, estimator: EnvEstimator | None = None,
                 rollout: MotionModel | None = None,
                 latent_encode: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        if estimator is not None and estimator.model is not model:
            raise ValueError("the estimator must run on the episode's model")
        self.estimator = estimator
        self.scenario = scenario
        self.settings = settings or scenario.settings
        self.step_limit = step_limit or scenario.step_limit
        self.spec = get_robot(scenario.robot)
        if isinstance(model, DynamicsModel):
            if model.robot != scenario.robot:
                raise ValueError(f"{scenario.source}: a {model.robot} model cannot run a "
                                 f"{scenario.robot} scenario")
            model.eval()
            self.model: DynamicsModel | None = model
            self.model_name = model.kind
            motion: MotionModel | None = rollout   # None: the core plans through the model
        else:
            self.model = None
            self.model_name = getattr(model, "kind", ANALYTIC_MODEL)
            motion = model
        # the graph's loop: the planner node's core, with its guards (NaN/Inf state or latent,
        # a position jump: the safe command) and warm-up; each episode seeded by its seed
        self.core = PlannerCore(self.settings, self.model, self._critic(),
                                max_odom_jump_m=GRAPH_PLANNER.max_odom_jump_m, motion=motion)
        # the latent node's core: pairs, history and z̃ per stamp, as in the graph
        self.latents = LatentCore(self.model, encode=latent_encode) \
            if self.model is not None else None
        self.sim = sim if sim is not None else scenario.simulator()
        self.step_ns = self.core.episodes.step_ns   # the core's control period, ns

    # -- construction ---------------------------------------------------------------------
    def _critic(self):
        sc = self.scenario
        return make_critic(self.settings, sc.task, sc.goal,
                           path=sc.path() if sc.task == "path" else None,
                           reference=sc.position_reference() if sc.robot == "quadrotor" else None)

    def _monitor(self) -> Monitor:
        sc = self.scenario
        if sc.task == "goal":
            return GoalMonitor(sc.goal, sc.tolerance_m)
        if sc.task == "path":
            return PathMonitor(sc.path(), sc.fail_rmse_m)
        if sc.task == "msd_goal":
            return MSDMonitor(sc.goal[0], sc.tolerance_m, sc.velocity_tolerance_m_s)
        duration = self.step_limit * self.spec.dt
        if sc.task == "hover":
            return QuadrotorMonitor(sc.position_reference(), self.spec.dt,
                                    duration - sc.window_s, duration)
        return QuadrotorMonitor(sc.position_reference(), self.spec.dt, sc.window_s, duration)

    # -- the latent -------------------------------------------------------------------------
    def _latent(self, stamp_ns: int, state: np.ndarray, step: int) -> Latent:
        """The latent of the step stamped ``stamp_ns`` from the latent node's core (fed this
        step's factors and state; the previous applied action went in after its step): z [nz]
        and whether the history is complete, the warm-up gate the graph's planner takes from
        the latent node. With an estimator, z = g(ê) once the history is complete (form (b)).
        A plain motion model has no latent core: z None, complete after the robot's M
        steps."""
        if self.latents is None:
            return Latent(stamp_ns, None, step >= self.spec.history_len)
        self.latents.add_env(stamp_ns, self.sim.env_factors(), 0.0)
        out = [z for z in self.latents.add_odometry(stamp_ns, state, 0.0)
               if z.stamp_ns == stamp_ns]
        if not out:   # every input is there: the core answers at once
            raise RuntimeError(f"{self.model_name}: no latent for step {stamp_ns} ns "
                               f"({self.latents.counts})")
        latent = out[0]
        if self.estimator is not None and latent.history_complete:
            estimate = self.estimator.latent()[0].detach().cpu().double().numpy()
            self.latents.use_latent(estimate)   # as the graph's worker offers it: the core
            # then answers later stamps without encoding a history nobody reads
            latent = Latent(stamp_ns, estimate.copy(), True)
        return latent

    # -- one episode ------------------------------------------------------------------------
    def run(self, seed: int, record: bool = False,
            hook: EpisodeHook | None = None) -> EpisodeResult:
        """One episode with ``seed`` (module docstring): :func:`run_episodes` with this runner
        as its one slot; ``record`` keeps the trajectory; ``hook`` (online learning) may
        replace planned actions and sees every transition."""
        return next(run_episodes([self], [seed], record=[seed] if record else [], hook=hook))

    # -- the episode's parts, step by step (run_episodes interleaves its slots') ------------
    def start(self, seed: int, record: bool = False,
              hook: EpisodeHook | None = None) -> EpisodeRun:
        """Reset the simulator and the cores for the episode ``seed``."""
        sc = self.scenario
        if sc.robot == "diffdrive":
            self.sim.field = sc.friction_field(seed)
        state = self.sim.reset(seed, sc.start_state(seed))
        self.core.seed_next_episode(seed)
        # episodes follow each other on one stamp axis, EPISODE_GAP_STEPS + 1 steps apart (a new
        # episode for the cores' trackers, as in the graph); the latent core sees every stamp,
        # the planner core not those an online hook's exploration answered
        tracker = (self.latents if self.latents is not None else self.core).episodes
        latest = tracker.latest_ns
        start_ns = 0 if latest is None else latest + (EPISODE_GAP_STEPS + 1) * self.step_ns
        if self.estimator is not None:
            self.estimator.start_episode()
        monitor = self._monitor()
        monitor.update(0, state)
        return EpisodeRun(seed, start_ns, state, monitor, hook, record, states=[state],
                          done=self.step_limit <= 0,
                          changes_before=self.estimator.changes if self.estimator else 0)

    def latent(self, run: EpisodeRun) -> Latent:
        """Step ``run.steps``'s latent from the latent core (fed the step's state and factors)
        with its warm-up gate; with a deferred encoder (eval/batch.py) z is an array filled by
        the batch's one call."""
        k = run.steps
        return self._latent(run.start_ns + k * self.step_ns, run.state, k)

    def decide(self, run: EpisodeRun, latent: Latent) -> Command | PlanStep:
        """Step ``run.steps`` with its ``latent``: the command (warm-up while the history is
        incomplete, exploration, a guard's safe action) or the :class:`PlanStep` MPPI must
        plan."""
        k = run.steps
        stamp = run.start_ns + k * self.step_ns
        complete = latent.history_complete
        explore = run.hook.explore(k) if run.hook is not None and complete else None
        if explore is not None:
            return Command(np.asarray(explore, dtype=float), SOURCE_EXPLORE)
        return self.core.prepare(stamp, run.state, latent.z, history_complete=complete)

    def apply(self, run: EpisodeRun, action: np.ndarray) -> bool:
        """Apply ``action`` at step ``run.steps``: the simulator steps, the latent core, the
        estimator, the hook and the monitor see the transition; returns whether the episode
        is over (the monitor ended it or the step limit was reached)."""
        k = run.steps
        stamp = run.start_ns + k * self.step_ns
        hook = run.hook
        if hook is not None:
            before = self.latents.history(stamp)
            env = self.sim.env_factors()
        factors = self.sim.env_factors() if self.estimator is not None else None
        state = run.state
        known = bool(np.all(np.isfinite(state)))
        if self.latents is not None:   # the applied action, as the bridge's /cmd_applied
            self.latents.add_applied(stamp, action, 0.0)
        previous, state = state, self.sim.step(action)
        run.state = state
        seen = known and bool(np.all(np.isfinite(state)))   # a transition to learn from
        if self.estimator is not None and seen:
            self.estimator.observe(previous, action, state)
        if self.estimator is not None:   # ê after this transition, beside the factors it saw
            run.estimates.append(self.estimator.estimate)
            run.factors.append(factors)
        if hook is not None and seen:
            with torch.enable_grad():
                hook.observe(k, before, previous, np.asarray(action, dtype=float), state, env)
        run.steps = k + 1
        if run.record:
            run.states.append(state)
            run.actions.append(np.asarray(action, dtype=float))
        run.done = run.monitor.update(run.steps, state) or run.steps >= self.step_limit
        return run.done

    def result(self, run: EpisodeRun) -> EpisodeResult:
        """The finished episode's result."""
        return EpisodeResult(
            scenario=self.scenario.name, model=self.model_name, seed=run.seed, steps=run.steps,
            wall_s=run.wall_share_s,
            metrics={**run.monitor.result(), **(estimate_metrics(
                np.array(run.estimates), np.array(run.factors), self.estimator.changes
                - run.changes_before) if self.estimator is not None else {})},
            states=np.array(run.states) if run.record else None,
            actions=np.array(run.actions).reshape(-1, self.spec.nu) if run.record else None,
            effective_samples=np.array(run.effective_samples, dtype=float) if run.record
            else None)


@torch.no_grad()
def run_episodes(runners: Sequence[EpisodeRunner], seeds: Sequence[int],
                 record: Sequence[int] = (), hook: EpisodeHook | None = None,
                 latent_batch: LatentBatch | None = None) -> Iterator[EpisodeResult]:
    """The episode loop (module docstring): the episodes of ``seeds``, up to one per runner
    (slot) at a time, yielded as they finish (not in seed order); trajectories kept for the
    seeds in ``record``; ``hook`` (online learning) in every episode. Per step, for the
    episodes running: every latent (one batched ``model.latent`` call through
    ``latent_batch`` when the slots defer to it), every decision, the steps that need MPPI as
    one batched step (the slots must then plan on one motion model), every action applied.
    A finished episode leaves and, while seeds remain, the next one starts in its slot. A
    record's ``wall_s`` is the episode's share of the loop's time (each step's time divided
    among the episodes in it), so the shares of a run add up to its wall time."""
    queue = deque(seeds)
    active: list[tuple[EpisodeRunner, EpisodeRun]] = []

    def start(runner: EpisodeRunner) -> None:
        tick, seed = time.perf_counter(), queue.popleft()
        run = runner.start(seed, record=seed in record, hook=hook)
        run.wall_share_s = time.perf_counter() - tick
        active.append((runner, run))

    for runner in runners[:len(queue)]:
        start(runner)
    while active:
        tick = time.perf_counter()
        latents = [runner.latent(run) for runner, run in active]
        if latent_batch is not None:
            latent_batch.run()   # fills the latents deferred above
        steps = [runner.decide(run, z) for (runner, run), z in zip(active, latents, strict=True)]
        planned = [i for i, s in enumerate(steps) if isinstance(s, PlanStep)]
        if planned:
            commands = plan_steps([active[i][0].core for i in planned],
                                  [steps[i] for i in planned])
            for i, command in zip(planned, commands, strict=True):
                steps[i] = command
                _, run = active[i]
                if run.record:
                    run.effective_samples.append(command.effective_samples)
        finished = [runner.apply(run, step.action)
                    for (runner, run), step in zip(active, steps, strict=True)]
        share = (time.perf_counter() - tick) / len(active)
        for _, run in active:
            run.wall_share_s += share
        done = [a for a, f in zip(active, finished, strict=True) if f]
        active = [a for a, f in zip(active, finished, strict=True) if not f]
        for runner, run in done:
            yield runner.result(run)
            if queue:
                start(runner)


@dataclass
class EpisodeRun:
    """A running episode (:meth:`EpisodeRunner.start`): its seed, stamp origin (ns), current
    state, monitor, hook, whether its trajectory is kept, steps applied, whether it is over
    and, recorded, its states, actions and planned steps' effective sample sizes.
    ``wall_share_s``: the episode's share of the loop's wall time (:func:`run_episodes`)."""

    seed: int
    start_ns: int
    state: np.ndarray
    monitor: Monitor
    hook: EpisodeHook | None
    record: bool
    steps: int = 0
    done: bool = False
    wall_share_s: float = 0.0
    states: list[np.ndarray] = field(default_factory=list)
    actions: list[np.ndarray] = field(default_factory=list)
    effective_samples: list[float | None] = field(default_factory=list)
    estimates: list[np.ndarray] = field(default_factory=list)
    factors: list[np.ndarray] = field(default_factory=list)
    changes_before: int = 0


#: A change of a true factor larger than this between two steps is a step of the factor, after
#: which the record counts the steps until ê is back within :data:`RECONVERGED_WITHIN` of it.
FACTOR_STEP = 1.0
RECONVERGED_WITHIN = 0.3


def estimate_metrics(estimates: np.ndarray, factors: np.ndarray, changes: int
                     ) -> dict[str, Any]:
    """What an episode with form (b)'s estimator records of it: ê after every step
    (``estimate_per_step`` [steps][ne], 3 decimals), the changes its test detected, and for
    each step of a true factor (a change > :data:`FACTOR_STEP` between two steps) the control
    steps after it until every factor of ê is within :data:`RECONVERGED_WITHIN` of the new
    value (None: never in the episode)."""
    if len(estimates) == 0:
        return {"estimate_per_step": [], "estimator_changes": changes,
                "factor_steps": [], "estimate_reconverged_steps": []}
    jumps = np.flatnonzero(np.max(np.abs(np.diff(factors, axis=0)), axis=1) > FACTOR_STEP) + 1
    close = np.max(np.abs(estimates - factors), axis=1) <= RECONVERGED_WITHIN
    reconverged = []
    for k in jumps:
        later = np.flatnonzero(close[k:])
        reconverged.append(int(later[0]) if later.size else None)
    return {"estimate_per_step": np.round(estimates, 3).tolist(),
            "estimator_changes": int(changes), "factor_steps": jumps.tolist(),
            "estimate_reconverged_steps": reconverged}


def quick_settings(settings: MPPISettings, num_samples: int) -> MPPISettings:
    """``settings`` with at most ``num_samples`` MPPI samples (``--quick`` runs)."""
    return replace(settings, num_samples=min(settings.num_samples, num_samples))
