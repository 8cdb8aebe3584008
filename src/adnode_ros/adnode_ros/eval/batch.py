"""Batched episodes: B episodes of one (scenario, model) at once, through the one episode loop
(``eval.episode.run_episodes``) and the graph's cores.

B slots, each an :class:`~adnode_ros.eval.episode.EpisodeRunner` with its own simulator,
planner core (warm start, MPPI noise, warm-up and exploration streams, guards), latent core
(pairs, history, held latent) and monitor; every episode is seeded by its seed as a serial run
is, and has its own step limit. Per batched step, for the episodes in the batch:

1. each latent core is fed the step's state and factors; the latents they compute go into one
   ``model.latent`` call (:class:`~adnode_ros.control.latent_core.LatentBatch`);
2. each planner core decides (warm-up, guards); the steps that need MPPI are planned together
   by :func:`~adnode_ros.control.planner_core.plan_steps`: one batched MPPI over B × N samples
   through the fused rollout (``mppi.plan_batch``);
3. each action is applied to its own simulator and the monitors decide; a finished episode
   leaves the batch and, while seeds remain, the next seed starts in its slot.

Each episode's records are what a serial run gives, up to float rounding: in float64 the
trajectories agree to ~1e-12 m (tests/unit/test_eval_batch.py); in float32 the different
summation order of the batched matmuls can flip a marginal episode. A table's ``--batch 1``
runs :meth:`EpisodeRunner.run` (the same loop with one slot and the core's own encoder,
eval/tables.run_block); a BatchRunner of one slot gives the same records
(tests/unit/test_eval_batch.py). A record's ``wall_s`` is the episode's share of the loop's
time.

Only a learned :class:`~adnode_ros.dynamics.DynamicsModel` without an online estimator is
batched: a plain motion model (the quadrotor oracle reads its own simulator's wind) or an
online row (whose model and estimator are adapted episode by episode) runs serially.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

from adnode_ros.control.latent_core import LatentBatch
from adnode_ros.control.mppi import DynamicsMotionModel, MPPISettings
from adnode_ros.dynamics import DynamicsModel
from adnode_ros.eval.episode import EpisodeResult, EpisodeRunner, run_episodes
from adnode_ros.eval.scenario import Scenario

#: ``--batch``'s default per robot, measured on the project's 2-core machine
#: (benchmarks/README.md, "bench eval"): the diff-drive and mass-spring-damper steps gain from
#: batching; the quadrotor's N 4096 × H 40 rollout is compute-bound already and its batched
#: activations leave the caches (B 2 and 4 ran 10–30 % slower per episode than B 1).
DEFAULT_BATCH = {"diffdrive": 16, "sphero": 16, "msd": 16, "quadrotor": 1}


def default_batch(robot: str) -> int:
    """The measured default batch of ``robot`` (:data:`DEFAULT_BATCH`)."""
    return DEFAULT_BATCH[robot]


class BatchRunner:
    """Runs seeds of one scenario with one learned model, ``batch`` episodes at a time
    (module docstring).

    Args:
        scenario: the experiment.  model: the learned model (shared by every slot).
        batch: B, the most episodes run together (>= 1).
        settings: the planner settings; default the scenario's.  step_limit: as
            :class:`EpisodeRunner`'s.
    """

    def __init__(self, scenario: Scenario, model: DynamicsModel, batch: int,
                 settings: MPPISettings | None = None, step_limit: int | None = None) -> None:
        if batch < 1:
            raise ValueError(f"batch must be >= 1, got {batch}")
        if not isinstance(model, DynamicsModel):
            raise ValueError(f"only a learned model is batched, not {type(model).__name__}")
        self.batch = batch
        self.latents = LatentBatch(model)
        settings = settings or scenario.settings
        rollout = DynamicsMotionModel(model)   # one motion model: one batched rollout
        self.runners = [EpisodeRunner(scenario, model, settings, step_limit, rollout=rollout,
                                      latent_encode=self.latents.defer)
                        for _ in range(batch)]

    def run(self, seeds: Sequence[int], record: Sequence[int] = ()) -> Iterator[EpisodeResult]:
        """The episodes of ``seeds`` (trajectories kept for the seeds in ``record``), yielded
        as they finish (not in seed order): the episode loop with these slots."""
        return run_episodes(self.runners, seeds, record, latent_batch=self.latents)
