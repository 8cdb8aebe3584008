"""Online dynamics learning in closed loop, adapt-then-freeze (paper Section 4.3, Algorithm 1).

Per online seed g, a fresh copy of the AD-NODE (Phase 2) checkpoint flies ``episodes`` (10)
adaptation episodes in the experiment's wind with online learning on; then it is frozen and
evaluated on the held-out episodes of that seed: the evaluation seeds s with
s // ``group_size`` = g (group_size 8: one episode per cube vertex). Results therefore do not
depend on the order in which evaluation episodes run, and every held-out episode is paired with
the same episode (start, wind draw, warm-up) of the unadapted model.

An adaptation episode is the hover task (goal at the origin, the scenario's length) from a start
drawn uniformly in the 0.4 m cube (level, at rest), with the planner and the wind of the
evaluated scenario and an episode seed (``seed_base`` + g·episodes + i) that no evaluation
uses. After the M warm-up steps, each step applies with probability ``explore_prob`` a random
action (nominal + N(0, σ_MPPI), clipped: docs/architecture.md's exploration action) instead of the
planned
one, and every transition with a complete history goes to the updater:

- form (a), :class:`~adnode_ros.training.online.latent_regression.LatentRegressionUpdater`
  (Algorithm 1): (the M pairs before step k, e_k), regressing h(history) onto g(e_k); needs the privileged e_k. Each
  mini-batch is joined by as many replayed windows of the training distribution
  (``prior_trajectories`` runs of the robot's collection policy, factors in the training range,
  simulated afresh per online seed), so h keeps answering the factors it was trained on instead
  of collapsing onto the adaptation's one wind;
- form (b), :class:`~adnode_ros.training.online.env_estimator.EnvEstimator`: no privileged data; a
  Kalman-filter estimate ê of the factors from every observed transition through the frozen g
  and state net, z̃ = g(ê) (on g's image), with a bounded step and a guard on held-back recent
  transitions. Each adaptation episode starts from the estimate the previous one ended with; the
  adapted checkpoint keeps that estimate as the prior, and the estimator keeps running (from the
  prior, restarted each episode) in every held-out episode — the per-step part of the form.

A form (a) update (``steps_per_update`` Adam steps on replayed mini-batches) runs inside the
control loop whenever ``period_steps`` samples have arrived since the last one, so an adaptation
is deterministic. The adapted model is saved as a checkpoint with the protocol and its adaptation
log, and a resumed table reuses it instead of adapting again.
"""

from __future__ import annotations

import copy
import hashlib
import json
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from adnode_ros.collect.simulated import training_policy_windows
from adnode_ros.control.mppi import MPPISettings
from adnode_ros.dynamics import CheckpointError, DynamicsModel, load_model, save_model
from adnode_ros.dynamics.checkpoint import read_config
from adnode_ros.eval.episode import EpisodeRunner
from adnode_ros.eval.scenario import CUBE_EDGE, LEVEL_AT_REST, Scenario
from adnode_ros.robots.registry import get_robot
from adnode_ros.training.online.env_estimator import EnvEstimator, EnvEstimatorSettings
from adnode_ros.training.online.latent_regression import LatentRegressionUpdater, OnlineSettings

#: The model adapted online and the two forms.
BASE_KIND = "adnode_p2"
FORMS = ("a", "b")
#: Per form, the protocol fields only the other form reads: left out of its digest. Form (a)
#: regresses h with replayed training runs (``updater``, ``prior_trajectories``); form (b)
#: runs the factor estimator (``estimator``).
OTHER_FORM_FIELDS = {"a": ("estimator",), "b": ("updater", "prior_trajectories")}
#: Second word of the exploration generator's seed (the warm-up and start streams differ).
EXPLORE_STREAM = 0xE8F1
#: Second word of the seed of form (a)'s replayed training-distribution runs.
PRIOR_STREAM = 0x9A1C
#: Form (b)'s range on the quadrotor: training drew d_x ~ U[-1, 1] N with d_y = d_z = 0, so g
#: only knows d_x; ê's d_x may go to ±5 N (5× the training range, beyond the 3.5 N of the online
#: experiment), d_y and d_z are held at 0.
QUADROTOR_ESTIMATOR = EnvEstimatorSettings(low=(-5.0, 0.0, 0.0), high=(5.0, 0.0, 0.0),
                                           prior=(0.0, 0.0, 0.0))


def online_kind(form: str) -> str:
    """The model name of the online rows: ``adnode_p2_online_a`` / ``_b``."""
    if form not in FORMS:
        raise ValueError(f"online form must be one of {', '.join(FORMS)}, got {form!r}")
    return f"{BASE_KIND}_online_{form}"


#: Model name -> online form.
ONLINE_KINDS = {online_kind(f): f for f in FORMS}
ONLINE_LABELS = {online_kind("a"): "AD-NODE (P2) + online (a)",
                 online_kind("b"): "AD-NODE (P2) + online (b)"}


@dataclass(frozen=True)
class OnlineProtocol:
    """Adapt-then-freeze (module docstring); the paper gives no values, these are ours.

    Attributes:
        episodes: adaptation episodes per online seed.
        group_size: held-out evaluation episodes per online seed (eval seed s → online seed
            s // group_size).
        explore_prob: probability of an exploration action per step after the warm-up.
        start_edge_m: adaptation starts are drawn uniformly in a cube of this edge (m) about
            the origin.
        seed_base: adaptation episode seeds are seed_base + g·episodes + i.
        step_limit: control steps per adaptation episode (None: the scenario's).
        updater: form (a)'s replay buffer, mini-batch, learning rate and update period.
        prior_trajectories: form (a)'s replayed runs of the training distribution per online
            seed (0: none, Algorithm 1 as written).
        estimator: form (b)'s range, noise levels, step bound and guard.
    """

    episodes: int = 10
    group_size: int = 8
    explore_prob: float = 0.1
    start_edge_m: float = CUBE_EDGE
    seed_base: int = 1_000_000
    step_limit: int | None = None
    updater: OnlineSettings = field(default_factory=OnlineSettings)
    prior_trajectories: int = 40
    estimator: EnvEstimatorSettings = QUADROTOR_ESTIMATOR

    def __post_init__(self) -> None:
        if self.episodes < 1 or self.group_size < 1:
            raise ValueError("episodes and group_size must be >= 1")
        if self.prior_trajectories < 0:
            raise ValueError("prior_trajectories must be >= 0")
        if not 0.0 <= self.explore_prob <= 1.0:
            raise ValueError(f"explore_prob must be in [0, 1], got {self.explore_prob}")

    def as_dict(self, form: str | None = None) -> dict[str, Any]:
        """The protocol's fields; with ``form``, only those that form reads
        (:data:`OTHER_FORM_FIELDS` of the other form left out)."""
        values = asdict(self)
        if form is not None:
            online_kind(form)   # a known form, or a clear error
            for name in OTHER_FORM_FIELDS[form]:
                values.pop(name)
        return values

    def digest(self, form: str) -> str:
        """16 hex digits identifying what ``form`` runs of the protocol: part of each of its
        episodes' keys and of its adapted checkpoints'. A setting of one form leaves the
        other form's digest, and so its records, as they are."""
        text = json.dumps(self.as_dict(form), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def online_seed(self, eval_seed: int) -> int:
        """The online seed whose adapted model runs evaluation episode ``eval_seed``."""
        return eval_seed // self.group_size

    def episode_seeds(self, online_seed: int) -> tuple[int, ...]:
        """The adaptation episodes' seeds of ``online_seed``."""
        first = self.seed_base + online_seed * self.episodes
        return tuple(range(first, first + self.episodes))


#: ``--quick``: two short adaptation episodes and updates on tiny mini-batches (a smoke test).
QUICK_PROTOCOL = OnlineProtocol(episodes=2, updater=OnlineSettings(
    batch_size=4, period_steps=4, steps_per_update=2), prior_trajectories=2)


def adaptation_scenario(scenario: Scenario, protocol: OnlineProtocol,
                        step_limit: int | None = None) -> Scenario:
    """The hover-from-random-starts scenario of the adaptation episodes in ``scenario``'s
    ``adaptation_wind`` (default its wind), named after that wind, so every cell of one
    adaptation wind shares it."""
    if scenario.robot != "quadrotor" or scenario.wind is None:
        raise ValueError(f"{scenario.source}: online adaptation runs on quadrotor scenarios "
                         f"with a wind, not {scenario.robot!r}")
    half = protocol.start_edge_m / 2.0
    rest = tuple(LEVEL_AT_REST)
    wind = scenario.adaptation_wind or scenario.wind
    options = "".join(f"_{k}{v}" for k, v in sorted(wind.options.items()))
    return replace(
        scenario, name=f"adapt_{wind.name}{options}", wind=wind, adaptation_wind=None,
        task="hover", goal=(0.0,) * 3,
        reference={}, starts="uniform",
        start_options={"low": (-half,) * 3 + rest, "high": (half,) * 3 + rest},
        seeds=(protocol.seed_base,),
        step_limit=protocol.step_limit or step_limit or scenario.step_limit,
        description=f"online adaptation in {scenario.wind.name} wind")


class OnlineLearningHook:
    """The :class:`~adnode_ros.eval.episode.EpisodeHook` of an adaptation episode: exploration
    actions, and form (a)'s updater fed every transition (form (b)'s estimator is fed by the
    runner itself, in adaptation and held-out episodes alike)."""

    def __init__(self, updater: LatentRegressionUpdater | None, form: str,
                 settings: MPPISettings, explore_prob: float) -> None:
        self.updater = updater
        self.form = form
        self.explore_prob = explore_prob
        spec = get_robot(settings.robot)
        low, high = settings.bounds
        self.low, self.high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
        self.nominal = np.clip(np.asarray(spec.safe_action, dtype=float), self.low, self.high)
        self.sigma = np.asarray(settings.noise_sigma, dtype=float)
        self.losses: list[float] = []
        self.samples = 0
        self.explored = 0
        self.reset(0)

    def reset(self, seed: int) -> None:
        """Episode start: the exploration draws restart from the episode ``seed``."""
        self._rng = np.random.default_rng([seed, EXPLORE_STREAM])

    def explore(self, step: int) -> np.ndarray | None:
        if self.explore_prob <= 0.0 or self._rng.random() >= self.explore_prob:
            return None
        self.explored += 1
        draw = self.nominal + self.sigma * self._rng.standard_normal(self.nominal.shape)
        return np.clip(draw, self.low, self.high)

    def observe(self, step: int, history: np.ndarray | None, state: np.ndarray,
                action: np.ndarray, next_state: np.ndarray, env: np.ndarray) -> None:
        if history is None:
            return
        self.samples += 1
        if self.updater is None:
            return
        self.updater.add(history, env)
        if self.updater.due():
            self.losses.append(self.updater.update())


@dataclass(frozen=True)
class Adaptation:
    """An adapted (frozen) model, the log of its adaptation episodes, and what adapted it:
    form (a)'s updater (its replay buffer holds every sample of the adaptation) or form (b)'s
    estimator (its prior is the adapted estimate)."""

    model: DynamicsModel
    log: dict[str, Any]
    updater: LatentRegressionUpdater | None = None
    estimator: EnvEstimator | None = None


def prior_windows(model: DynamicsModel, trajectories: int,
                  online_seed: int) -> dict[str, np.ndarray] | None:
    """Form (a)'s replayed training-distribution windows (history, e) of ``online_seed``, or
    None without ``trajectories``."""
    if trajectories == 0:
        return None
    windows = training_policy_windows(model.robot, trajectories, model.history_len,
                                      seed=[online_seed, PRIOR_STREAM])
    return {"history": windows.history, "env": windows.env[:, 0]}


def make_updater(model: DynamicsModel, settings: OnlineSettings, seed: int,
                 prior: dict[str, np.ndarray] | None = None) -> LatentRegressionUpdater:
    """Form (a)'s updater on ``model`` (adaptive module only), replay sampling seeded."""
    return LatentRegressionUpdater(model, settings, seed=seed, prior=prior)


def adapt(base: DynamicsModel, scenario: Scenario, form: str, online_seed: int,
          protocol: OnlineProtocol, settings: MPPISettings,
          step_limit: int | None = None) -> Adaptation:
    """Run the adaptation episodes of ``online_seed`` on a copy of ``base`` (module
    docstring) and return the frozen copy with its log (``base`` is not modified). Torch's
    global generator (the CNN's dropout during updates) is seeded with ``online_seed`` inside
    and restored after, so an adaptation is reproducible."""
    if form not in FORMS:
        raise ValueError(f"online form must be one of {', '.join(FORMS)}, got {form!r}")
    model = copy.deepcopy(base)
    model.eval()
    updater = estimator = None
    if form == "a":
        updater = make_updater(model, protocol.updater, online_seed,
                               prior_windows(model, protocol.prior_trajectories, online_seed))
    else:
        estimator = EnvEstimator(model, protocol.estimator)
    hook = OnlineLearningHook(updater, form, settings, protocol.explore_prob)
    adapt_sc = adaptation_scenario(scenario, protocol, step_limit)
    runner = EpisodeRunner(adapt_sc, model, settings=settings, step_limit=adapt_sc.step_limit,
                           estimator=estimator)
    episodes = []
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(online_seed)
        for seed in protocol.episode_seeds(online_seed):
            hook.reset(seed)
            updates = updater.updates if updater is not None else estimator.updates
            result = runner.run(seed, hook=hook)
            done = updater.updates if updater is not None else estimator.updates
            episode = {"seed": seed, "rmse_m": result.metrics["rmse_m"],
                       "updates": done - updates, "wall_s": round(result.wall_s, 2)}
            if estimator is not None:
                estimator.adopt()   # the next episode starts where this one ended
                episode["estimate"] = [round(float(v), 4) for v in estimator.estimate]
            episodes.append(episode)
    for p in model.parameters():
        p.requires_grad_(False)
    model.eval()
    log = {"form": form, "online_seed": online_seed, "scenario": adapt_sc.name,
           "wind": {"name": adapt_sc.wind.name, **adapt_sc.wind.options},
           "step_limit": adapt_sc.step_limit, "num_samples": settings.num_samples,
           "protocol": protocol.as_dict(form), "protocol_digest": protocol.digest(form),
           "samples": hook.samples, "explored": hook.explored,
           "updates": updater.updates if updater is not None else estimator.updates,
           "losses": [round(v, 6) for v in hook.losses], "episodes": episodes}
    if estimator is not None:
        log["rejected"] = estimator.rejected
        log["estimator"] = estimator.state()
    return Adaptation(model, log, updater, estimator)


class AdaptedModels:
    """Adapted checkpoints of one table under ``<raw_dir>/adapted/<scenario>/<kind>_seed<g>``,
    made on first use and reused while their base digest, protocol, step limit and sample count
    match (``resume``); without ``resume`` they are made afresh."""

    def __init__(self, raw_dir: Path, base: DynamicsModel, base_digest: str,
                 protocol: OnlineProtocol, resume: bool) -> None:
        self.raw_dir = raw_dir
        self.base = base
        self.base_digest = base_digest
        self.protocol = protocol
        self.resume = resume
        self._made: set[Path] = set()
        self._cache: dict[Path, DynamicsModel] = {}

    def path(self, scenario: Scenario, kind: str, online_seed: int,
             step_limit: int | None) -> Path:
        name = adaptation_scenario(scenario, self.protocol, step_limit).name
        return self.raw_dir / "adapted" / name / f"{kind}_seed{online_seed}"

    def _matches(self, path: Path, expected: dict[str, Any]) -> bool:
        try:
            info = read_config(path).get("training", {}).get("online_learning", {})
        except (CheckpointError, OSError, ValueError):
            return False
        return all(info.get(k) == v for k, v in expected.items())

    def get(self, scenario: Scenario, kind: str, online_seed: int, settings: MPPISettings,
            step_limit: int | None = None) -> tuple[DynamicsModel, EnvEstimator | None]:
        """The frozen model of (scenario's wind, form, online seed), loaded or adapted now,
        with form (b)'s estimator on it (None for form (a))."""
        form = ONLINE_KINDS[kind]
        path = self.path(scenario, kind, online_seed, step_limit)
        if path in self._cache:
            return self._cache[path]
        expected = {"base_digest": self.base_digest, "protocol_digest": self.protocol.digest(form),
                    "num_samples": settings.num_samples, "form": form,
                    "step_limit": adaptation_scenario(scenario, self.protocol,
                                                      step_limit).step_limit}
        reuse = (self.resume or path in self._made) and self._matches(path, expected)
        if reuse:
            model = load_model(path, robot=scenario.robot)
            model.eval()
            info = read_config(path)["training"]["online_learning"]
            estimator = EnvEstimator.from_state(model, info["estimator"]) if form == "b" \
                else None
        else:
            result = adapt(self.base, scenario, form, online_seed, self.protocol, settings,
                           step_limit)
            model, estimator = result.model, result.estimator
            log = {**result.log, "base_digest": self.base_digest}
            save_model(model, path, training={"online_learning": log})
            self._append_log(log)
            self._made.add(path)
        self._cache[path] = (model, estimator)
        return model, estimator

    def _append_log(self, log: dict[str, Any]) -> None:
        out = self.raw_dir / "adaptation.jsonl"
        out.parent.mkdir(parents=True, exist_ok=True)
        with out.open("a") as f:
            f.write(json.dumps({k: v for k, v in log.items() if k != "losses"}) + "\n")

