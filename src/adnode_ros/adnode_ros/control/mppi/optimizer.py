"""The MPPI optimiser: sample, clip, roll out, weigh, update (nav2_mppi_controller's split:
settings, noise, motion model, critics, optimiser).

One control step (``MPPI.plan``), repeated ``iterations`` times from the warm-started mean μ [H, nu]:

    ε ~ N(0, diag σ²) [N, H, nu];  U = clip(μ + ε, low, high)
    X = rollout(x₀, U, z) [N, H+1, nx];  J = critic(X, U) [N]
    w = softmax(−(J − min J) / λ);  μ ← Σₙ wₙ Uₙ

then the first action of μ is returned (clipped), with μ's predicted trajectory, and μ is
shifted one step for the next call (the last action repeated). The caller computes z once per
step (``encode_history`` / ``encode_env``) and that z conditions every rollout.

The step is written once, :func:`plan_batch`: B planners at once (B episodes of one task and
one model, each with its own state, z, time, warm start, noise stream and critic references):
one rollout of B × N samples, one cost call on [B, N] (``critics.stack_critics``), B softmaxes
and mean updates as one batched matmul. ``MPPI.plan`` is a batch of one. A planner's result in
a batch is what it gets alone, up to float rounding.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch

from adnode_ros.control.mppi.critics import Critic, stack_critics
from adnode_ros.control.mppi.motion_model import MotionModel
from adnode_ros.control.mppi.noise import GaussianNoise
from adnode_ros.control.mppi.settings import MPPISettings
from adnode_ros.robots.registry import get_robot


class NoiseSource(Protocol):
    """What the optimiser draws ε from (:class:`GaussianNoise`, or a test's fixed tensor)."""

    def sample(self) -> torch.Tensor:
        """ε [N, H, nu]."""
        ...

    def reset(self, seed: int) -> None:
        """Restart the draws from ``seed``."""
        ...


@dataclass(frozen=True)
class PlanResult:
    """One control step's output; tensors on the planner's device.

    Attributes:
        action: the command to apply, [nu], within the bounds.
        sequence: the optimised mean control sequence μ [H, nu] (before the warm-start shift).
        trajectory: states predicted under ``sequence`` [H+1, nx] (row 0 = current state), e.g.
            for ``/robot/planned_path``.
        min_cost: the lowest sample cost of the last iteration, scalar.
        effective_samples: 1 / Σ w², the effective sample size of the last iteration (1…N).
        rollouts: the first ``MPPI.keep_rollouts`` sampled rollouts of the last iteration
            [K, H+1, nx] (the samples are independent draws, so the first K are a fair subset;
            e.g. for the planner's rollout markers), or None when none were asked for.
        rollout_costs: their costs J [K], or None.
    """

    action: torch.Tensor
    sequence: torch.Tensor
    trajectory: torch.Tensor
    min_cost: torch.Tensor
    effective_samples: torch.Tensor
    rollouts: torch.Tensor | None = None
    rollout_costs: torch.Tensor | None = None


class MPPI:
    """Batched MPPI (module docstring).

    Args:
        settings: horizon, samples, λ, σ, bounds, seed, device, dtype, warm start.
        motion_model: rolls out [N, H, nu] sequences (``DynamicsMotionModel`` /
            ``FunctionMotionModel``), on ``settings.torch_device``.
        critic: the cost (``GoalCritic``, ``PathCritic``, ``QuadrotorCritic``, ``MSDCritic``).
        noise: where ε comes from; default a :class:`GaussianNoise` seeded with
            ``settings.seed``.

    ``keep_rollouts`` (default 0) asks the next steps for that many sampled rollouts and
    their costs in :class:`PlanResult` (copies taken after the cost: the step itself is
    unchanged).
    """

    keep_rollouts: int = 0

    def __init__(self, settings: MPPISettings, motion_model: MotionModel, critic: Critic,
                 noise: NoiseSource | None = None) -> None:
        self.settings = settings
        self.motion_model = motion_model
        self.critic = critic
        self.device = settings.torch_device
        self.dtype = settings.torch_dtype
        spec = get_robot(settings.robot)
        low, high = settings.bounds
        self.low, self.high = self._tensor(low), self._tensor(high)
        self.nominal = torch.clamp(self._tensor(spec.safe_action), self.low, self.high)
        shape = (settings.num_samples, settings.horizon, spec.nu)
        self.noise = noise if noise is not None else GaussianNoise(
            settings.noise_sigma, settings.num_samples, settings.horizon, settings.seed,
            self.device, self.dtype)
        self._mean = self.nominal.expand(settings.horizon, -1).clone()
        self._samples = torch.empty(shape, device=self.device, dtype=self.dtype)
        self._flat_samples = self._samples.view(settings.num_samples, -1)
        warm_up = getattr(motion_model, "warm_up", None)
        if warm_up is not None:  # e.g. the fused rollout's first calls are slow
            warm_up(settings.num_samples, settings.horizon, self.dtype, self.device)

    def _tensor(self, values: tuple[float, ...]) -> torch.Tensor:
        return torch.tensor(values, device=self.device, dtype=self.dtype)

    @property
    def mean(self) -> torch.Tensor:
        """A copy of the current (warm-start) mean sequence [H, nu]."""
        return self._mean.clone()

    def reset(self, seed: int | None = None) -> None:
        """Episode start: clear the warm start (mean = nominal action); with ``seed``, restart
        the noise from it."""
        self._mean.copy_(self.nominal.expand_as(self._mean))
        if seed is not None:
            self.noise.reset(seed)

    def plan(self, state: np.ndarray | torch.Tensor, z: torch.Tensor | None = None,
             time: float = 0.0) -> PlanResult:
        """One control step from ``state`` [nx] with latent ``z`` [1, nz] (or [N, nz], whose
        row 0 then also predicts ``trajectory``; None for a motion model without one) at
        ``time`` (s since the episode start, for time-indexed references): :func:`plan_batch`
        of this planner alone. Raises ValueError on a non-finite state."""
        x0 = torch.as_tensor(state, dtype=self.dtype)
        if x0.dim() != 1:   # (plan_batch checks that it is finite)
            raise ValueError(f"MPPI state must be a finite vector [nx], got {x0.tolist()}")
        return plan_batch([self], x0[None], z, [time])[0]


def plan_batch(planners: Sequence[MPPI], states: np.ndarray | torch.Tensor,
               z: torch.Tensor | None, times: Sequence[float]) -> list[PlanResult]:
    """One control step of every planner at once: the MPPI step (module docstring), written
    once; a single planner is a batch of one. ``states`` [B, nx], ``z`` [B, nz] (for one
    planner also [N, nz], a latent per sample; None for a motion model without a latent),
    ``times`` [B] (s since each episode's start). The planners must share one motion model and
    equal settings; each keeps its own warm start, noise and critic. Raises ValueError on a
    non-finite state.

    A batch of one keeps the single planner's shapes (state [nx], z as given, its own critic
    on [N] costs, the mean updated by one matrix-vector product), so its result is bit for bit
    what it was before batching existed; B > 1 rolls out B × N samples with the states and
    latents repeated per sample, costs [B, N] through ``critics.stack_critics`` and the means
    by one batched matmul."""
    first = planners[0]
    s = first.settings
    if len(planners) > 1 and any(p.motion_model is not first.motion_model or p.settings != s
                                 for p in planners):
        raise ValueError("batched planners must share one motion model and equal settings")
    b, n, h = len(planners), s.num_samples, s.horizon
    x0 = torch.as_tensor(states, dtype=first.dtype)
    if x0.dim() != 2 or x0.shape[0] != b or not bool(torch.isfinite(x0).all()):
        raise ValueError(f"MPPI states must be finite [{b}, nx], got {x0.tolist()}")
    with torch.no_grad():  # not inference_mode: callers may train on the results
        x0 = x0.to(first.device)
        for p, x, t in zip(planners, x0, times, strict=True):
            if not s.warm_start:
                p._mean.copy_(p.nominal.expand_as(p._mean))
            p.critic.prepare(x, t)
        if b == 1:   # the single planner's own buffers, shapes and critic
            samples, means = first._samples[None], first._mean[None]
            x_samples, z_samples, z_mean = x0[0], z, (None if z is None else z[:1])
            critic = first.critic
        else:
            nu = first._mean.shape[-1]
            samples = torch.empty(b, n, h, nu, device=first.device, dtype=first.dtype)
            means = torch.stack([p._mean for p in planners])   # [B, H, nu]
            x_samples = x0.repeat_interleave(n, dim=0)          # [B·N, nx]
            z_mean = z
            z_samples = None if z is None else z.repeat_interleave(n, dim=0)
            critic = stack_critics([p.critic for p in planners])
        flat = samples.view(b * n, h, -1)
        for _ in range(s.iterations):
            for i, p in enumerate(planners):   # ε ~ N(0, σ²) per planner; U = clip(μ + ε)
                torch.add(means[i], p.noise.sample(), out=samples[i])
            torch.clamp(samples, first.low, first.high, out=samples)
            rolled = first.motion_model.rollout(x_samples, flat, z_samples)
            cost = critic(rolled, flat) if b == 1 else critic(rolled.unflatten(0, (b, n)),
                                                              samples)
            cost = cost.view(b, n)                                   # J [B, N]
            kept = _kept_rollouts(planners, rolled, cost)
            min_cost = cost.min(dim=1, keepdim=True).values
            weights = torch.softmax((min_cost - cost) / s.lambda_, dim=1)
            if b == 1:   # μ ← Σₙ wₙ Uₙ
                torch.mv(first._flat_samples.t(), weights[0], out=first._mean.view(-1))
            else:
                means = torch.bmm(weights[:, None], samples.view(b, n, h * samples.shape[-1])
                                  ).view(b, h, -1)
        trajectories = first.motion_model.rollout(x0[0] if b == 1 else x0, means, z_mean)
        trajectories = trajectories.clone()   # [B, H+1, nx]: states predicted under μ
        results = []
        for i, p in enumerate(planners):
            sequence = means[i].clone()
            p._mean.copy_(sequence)
            if s.warm_start:   # shifted one step for the next call, the last action repeated
                p._mean[:-1] = sequence[1:]
            results.append(PlanResult(
                action=torch.clamp(sequence[0], first.low, first.high), sequence=sequence,
                trajectory=trajectories[i], min_cost=min_cost[i, 0],
                effective_samples=1.0 / (weights[i] ** 2).sum(), **kept[i]))
        return results


def _kept_rollouts(planners: Sequence[MPPI], rolled: torch.Tensor, cost: torch.Tensor
                   ) -> list[dict[str, torch.Tensor]]:
    """Per planner, copies of its first ``keep_rollouts`` rollouts [K, H+1, nx] and costs [K]
    of this iteration (the rollout buffer may be reused by the next rollout), as PlanResult
    fields; empty for a planner that asks for none."""
    kept: list[dict[str, torch.Tensor]] = []
    for i, p in enumerate(planners):
        k = min(p.keep_rollouts, cost.shape[1])
        if k <= 0:
            kept.append({})
            continue
        rows = rolled.unflatten(0, (len(planners), -1))[i, :k]
        kept.append({"rollouts": rows.clone(), "rollout_costs": cost[i, :k].clone()})
    return kept
