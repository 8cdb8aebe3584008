"""Online learning form (b) without privileged data: an estimate ê of the environment factors,
adapted through the frozen encoder g and state net, so the latent z̃ = g(ê) stays on g's image.

The update is a Kalman filter on ê — Neural-Fly's composite adaptation law (a regularised
recursive least-squares on a few coefficients over a frozen learned representation) with the
factors as the coefficients. Each observed transition (x_k, u_k, x_{k+1}):

1. prediction: P ← P + Q (``process_std``² per step, so ê can follow a factor that changes);
2. residual r = (x_{k+1} − f(x_k, u_k, g(ê))) / δ_std (the one-step state change's training
   spread, angles wrapped) and its linearisation J = ∂f/∂ê / δ_std by central differences
   through g and the state net (no autograd, so it runs inside ``torch.no_grad``);
3. change test: the factor offset d = J⁺ r that would explain this residual alone is kept
   for the last ``change_baseline`` + ``change_window`` steps; when the median of the last
   ``change_window`` offsets of a factor lies more than ``change_threshold`` robust standard
   deviations of it (1.4826 MAD / √window) from the median of the offsets before, and ê moved
   by that median predicts the window's transitions one step ahead better than ê, the factors
   changed: ê jumps by it (clipped to the range), P becomes its variance, the guard forgets
   the old transitions and this step makes no further correction (a wind step is followed
   within steps, not at ``max_step`` per step through a window of the old wind);
4. correction: K = P Jᵀ (J P Jᵀ + R)⁻¹ (R = ``residual_std``² I), Δ = K r, bounded to
   ``max_step`` per factor and clipped to [``low``, ``high``] — a stated range that may reach
   beyond the training factors (online learning is for the conditions training did not see);
5. guard: the candidate ê + Δ is kept only if its ``guard_horizon``-step prediction error on the
   ``guard_window`` transitions before the newest one (held back: the update did not use them)
   is not larger than the current ê's; otherwise ê and P stay (P keeps its prediction step).
   The guard reads only contiguous transitions: one whose x_k is not the last x_{k+1} starts
   afresh.

Factors whose range is a point (``low == high``: the factors training never varied, whose
effect g never learnt) are held at that value. :meth:`EnvEstimator.start_episode` restarts from
the prior (ê₀, P₀); :meth:`EnvEstimator.adopt` makes the current estimate the prior — what an
adaptation keeps and saves with the adapted checkpoint (:meth:`state`).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import torch

from adnode_ros.dynamics.base import DynamicsModel
from adnode_ros.settings import setting

#: Half-width of the central differences, in units of each factor's training spread (env_std).
DIFFERENCE_STEP = 0.05
#: Offsets the change test needs before the recent window, at least (a spread from fewer is
#: noise).
MIN_CHANGE_BASELINE = 10
#: The change test's settings (left out of :meth:`EnvEstimatorSettings.as_dict` while it is off).
CHANGE_TEST_FIELDS = ("change_window", "change_baseline", "change_threshold")
#: Without a stated range, each factor may go this many training spans beyond the training
#: factors (the checkpoint's latent anchors) on either side.
RANGE_EXTENSION = 1.0


@dataclass(frozen=True)
class EnvEstimatorSettings:
    """Settings of :class:`EnvEstimator` (module docstring); the paper gives none, these are
    ours. Factor values are in the robot's env-factor units (quadrotor: N)."""

    low: tuple[float, ...] = setting((), "lower bound of each factor (empty: the training "
                                     "factors' range widened by one span on each side)")
    high: tuple[float, ...] = setting((), "upper bound of each factor (low == high: held)")
    prior: tuple[float, ...] = setting((), "ê at start (empty: an adapted checkpoint's "
                                       "estimate, else the middle of the range)")
    prior_std: float = setting(1.0, "standard deviation of the prior, factor units")
    process_std: float = setting(0.05, "random-walk standard deviation per control step")
    residual_std: float = setting(0.5, "one-step residual standard deviation, in units of "
                                  "the training state-change spread")
    max_step: float = setting(0.25, "largest change of a factor per update, factor units")
    guard_window: int = setting(10, "held-back recent transitions the guard scores on")
    guard_horizon: int = setting(5, "prediction steps of the guard's error")
    change_window: int = setting(4, "recent factor offsets whose median the change test takes")
    change_baseline: int = setting(50, "offsets before them whose median and spread are the "
                                   "reference")
    change_threshold: float = setting(0.0, "a change: the recent median offset this many robust "
                                      "standard deviations from the reference (0: no change "
                                      "test; 5 was measured: docs/learning.md)")

    def __post_init__(self) -> None:
        for name in ("prior_std", "process_std", "residual_std", "max_step"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"estimator {name} must be > 0, got {value}")
        if self.guard_window < 0 or self.guard_horizon < 1:
            raise ValueError("estimator guard_window must be >= 0 and guard_horizon >= 1")
        if self.change_window < 1 or self.change_baseline < MIN_CHANGE_BASELINE or not (
                np.isfinite(self.change_threshold) and self.change_threshold >= 0):
            raise ValueError(f"estimator change_window must be >= 1, change_baseline >= "
                             f"{MIN_CHANGE_BASELINE} and change_threshold >= 0 (0: off), got "
                             f"{self.change_window}, {self.change_baseline}, "
                             f"{self.change_threshold}")
        if not self.low and not self.high:
            return   # the range comes from the model (:meth:`resolved`)
        low, high = np.asarray(self.low, float), np.asarray(self.high, float)
        if low.shape != high.shape or low.size == 0:
            raise ValueError(f"estimator low and high need one value per factor, got "
                             f"{list(self.low)} and {list(self.high)}")
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(low <= high)):
            raise ValueError(f"estimator range must be finite with low <= high, got "
                             f"{list(self.low)} .. {list(self.high)}")
        if not np.any(low < high):
            raise ValueError("estimator range holds every factor fixed (low == high): nothing "
                             "to estimate")
        if self.prior and (len(self.prior) != low.size or np.any(np.asarray(self.prior) < low)
                           or np.any(np.asarray(self.prior) > high)):
            raise ValueError(f"estimator prior {list(self.prior)} must have {low.size} values "
                             f"inside the range")

    def resolved(self, model: DynamicsModel) -> EnvEstimatorSettings:
        """These settings (only this class's fields) with the range stated: as given, or the
        training factors' (``model``'s latent anchors) widened by :data:`RANGE_EXTENSION`
        spans on each side."""
        own = EnvEstimatorSettings.from_dict(self.as_dict()) if self.low or self.high else None
        if own is not None:
            return own
        anchors = model.latent_anchors.detach().cpu().double().numpy()
        if anchors.shape[0] == 0:
            raise ValueError(f"the {model.robot} checkpoint records no training factors "
                             "(latent anchors): state the estimator's low and high")
        lo, hi = anchors.min(axis=0), anchors.max(axis=0)
        span = hi - lo
        return EnvEstimatorSettings.from_dict({
            **self.as_dict(), "low": (lo - RANGE_EXTENSION * span).tolist(),
            "high": (hi + RANGE_EXTENSION * span).tolist()})

    def as_dict(self) -> dict[str, Any]:
        """This class's fields (a subclass's extra ones left out), tuples as lists; with the
        change test off its settings are left out, so a protocol without it keeps the digest
        (and the records) it had before the test existed."""
        values = {f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v
                  for f in fields(EnvEstimatorSettings)}
        if not self.change_threshold:
            for name in CHANGE_TEST_FIELDS:
                values.pop(name)
        return values

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> EnvEstimatorSettings:
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


class EnvEstimator:
    """Form (b)'s per-step estimate of the factors on a frozen model (module docstring).

    Args:
        model: a model with an environment encoder g (``encode_env``); not modified.
        settings: range (none: from the model, :meth:`EnvEstimatorSettings.resolved`), noise
            levels, step bound and guard.
        prior: (ê₀ [ne], P₀ [nf, nf] over the free factors); default from ``settings``.
    """

    def __init__(self, model: DynamicsModel, settings: EnvEstimatorSettings,
                 prior: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        ne = model.spec.ne
        settings = settings.resolved(model)
        if len(settings.low) != ne:
            raise ValueError(f"estimator range has {len(settings.low)} factors, the "
                             f"{model.robot} model {ne}")
        model.encode_env(torch.zeros(1, ne, device=model.device))  # has g, or says so
        self.model, self.settings = model, settings
        self.low, self.high = np.asarray(settings.low, float), np.asarray(settings.high, float)
        self.free = np.flatnonzero(self.low < self.high)
        if prior is None:
            mean = np.asarray(settings.prior, float) if settings.prior \
                else (self.low + self.high) / 2.0
            cov = np.eye(self.free.size) * settings.prior_std ** 2
            prior = (mean, cov)
        self.prior = (np.array(prior[0], dtype=float), np.array(prior[1], dtype=float))
        if self.prior[0].shape != (ne,) or self.prior[1].shape != (self.free.size,) * 2:
            raise ValueError(f"estimator prior must be ê [{ne}] and P [{self.free.size}, "
                             f"{self.free.size}], got {self.prior[0].shape} and "
                             f"{self.prior[1].shape}")
        self._spread = model.norm.env_std.detach().cpu().double().numpy()[self.free]
        self.updates = 0
        self.rejected = 0
        self.changes = 0
        self.start_episode()

    # -- the estimate ------------------------------------------------------------------------
    @property
    def estimate(self) -> np.ndarray:
        """ê [ne] (a copy)."""
        return self.mean.copy()

    def start_episode(self) -> None:
        """Restart from the prior and forget the recent transitions."""
        self.mean, self.cov = self.prior[0].copy(), self.prior[1].copy()
        maxlen = self.settings.guard_window + self.settings.guard_horizon
        self._recent: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=max(maxlen, 1))
        self._last_state: np.ndarray | None = None
        self._offsets: deque[np.ndarray] = deque(maxlen=self.settings.change_baseline
                                                 + self.settings.change_window)
        self.last_offset = np.full(self.free.size, np.nan)

    def adopt(self) -> None:
        """The current (ê, P) becomes the prior of every later episode."""
        self.prior = (self.mean.copy(), self.cov.copy())

    @torch.no_grad()
    def latent(self) -> torch.Tensor:
        """z̃ = g(ê) [1, nz]."""
        return self.model.encode_env(self._tensor(self.mean[None]))

    def state(self) -> dict[str, Any]:
        """What an adapted checkpoint keeps: the settings and the prior."""
        return {"settings": self.settings.as_dict(), "prior_mean": self.prior[0].tolist(),
                "prior_cov": self.prior[1].tolist(),
                "updates": self.updates, "rejected": self.rejected}

    @classmethod
    def from_state(cls, model: DynamicsModel, state: dict[str, Any]) -> EnvEstimator:
        settings = EnvEstimatorSettings.from_dict(state["settings"])
        return cls(model, settings, (np.asarray(state["prior_mean"], float),
                                     np.asarray(state["prior_cov"], float)))

    # -- one transition ----------------------------------------------------------------------
    @torch.no_grad()
    def observe(self, state: np.ndarray, action: np.ndarray, next_state: np.ndarray) -> bool:
        """Update ê from the transition (x_k, u_k, x_{k+1}); returns whether the guard kept
        the update. Non-finite input raises ValueError (nothing is updated)."""
        x, u, x1 = (np.asarray(a, dtype=float).ravel() for a in (state, action, next_state))
        spec = self.model.spec
        if x.shape != (spec.nx,) or x1.shape != (spec.nx,) or u.shape != (spec.nu,) or not \
                (np.all(np.isfinite(x)) and np.all(np.isfinite(u)) and np.all(np.isfinite(x1))):
            raise ValueError(f"estimator transition must be finite {spec.nx} + {spec.nu} + "
                             f"{spec.nx} values")
        s = self.settings
        if self._last_state is not None and not np.array_equal(x, self._last_state):
            self._recent.clear()   # not the continuation of the last one: a new run for the guard
            self._last_state = None
        self.cov = self.cov + np.eye(self.free.size) * s.process_std ** 2
        # one batched step: ê and ê ± a small difference along each free factor
        step = DIFFERENCE_STEP * self._spread
        candidates = np.repeat(self.mean[None], 1 + 2 * self.free.size, axis=0)
        for i, f in enumerate(self.free):
            candidates[1 + 2 * i, f] += step[i]
            candidates[2 + 2 * i, f] -= step[i]
        c = len(candidates)
        predicted = self._predict(np.repeat(x[None], c, 0), np.repeat(u[None, None], c, 0),
                                  candidates)[:, 0]                             # [C, nx]
        residual = self._scaled(x1[None], predicted[:1])[0]                    # [nx]
        jac = np.stack([(self._scaled(predicted[1 + 2 * i][None], predicted[2 + 2 * i][None])[0])
                        / (2.0 * step[i]) for i in range(self.free.size)], axis=1)  # [nx, nf]
        jump = None
        if s.change_threshold:
            # the factor offset that would explain this residual alone (least squares via J)
            self.last_offset = np.linalg.lstsq(jac, residual, rcond=None)[0]
            jump = self._changed(self.last_offset)
        if jump is not None and self._explains_recent(jump[0], u, x1):
            # re-start at the change: ê moves by the window's mean offset, P is its variance
            shift, var = jump
            self.mean[self.free] = np.clip(self.mean[self.free] + shift, self.low[self.free],
                                           self.high[self.free])
            self.cov = np.diag(np.maximum(var, s.process_std ** 2))
            self._recent.clear()   # the old factor's transitions: the guard must not keep it
            self._recent.append((x, u))
            self._last_state = x1   # this residual went into the jump, not into a correction
            self.changes += 1
            return True
        innovation = jac @ self.cov @ jac.T + np.eye(spec.nx) * s.residual_std ** 2
        gain = self.cov @ jac.T @ np.linalg.inv(innovation)                      # [nf, nx]
        delta = np.clip(gain @ residual, -s.max_step, s.max_step)
        proposal = self.mean.copy()
        proposal[self.free] = np.clip(self.mean[self.free] + delta, self.low[self.free],
                                      self.high[self.free])
        kept = self._guard(proposal)
        if kept:
            self.mean = proposal
            self.cov = (np.eye(self.free.size) - gain @ jac) @ self.cov
            self.updates += 1
        else:
            self.rejected += 1
        self._recent.append((x, u))
        self._last_state = x1
        return kept

    def _changed(self, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Whether the recent factor offsets say the factors changed (module docstring, step
        3): the median of the last ``change_window`` offsets of a factor lies more than
        ``change_threshold`` robust standard deviations of the mean (1.4826 MAD / √window) from
        the median of the up to ``change_baseline`` offsets before them."""
        s = self.settings
        self._offsets.append(offset)
        w = s.change_window
        if s.change_threshold == 0 or len(self._offsets) < w + max(w, MIN_CHANGE_BASELINE):
            return None
        offsets = np.array(self._offsets)
        recent, before = np.median(offsets[-w:], axis=0), offsets[:-w]
        centre = np.median(before, axis=0)
        spread = 1.4826 * np.median(np.abs(before - centre), axis=0) / np.sqrt(w)
        shift = np.abs(recent - centre) / np.maximum(spread, 1e-9)
        if np.any(shift > s.change_threshold):
            self._offsets.clear()
            return recent - centre, spread ** 2
        return None

    def _explains_recent(self, shift: np.ndarray, u: np.ndarray, x1: np.ndarray) -> bool:
        """Whether ê moved by ``shift`` predicts the change window's transitions (the newest:
        action ``u`` to ``x1``) one step ahead better than ê (the median over them: one outlying
        transition decides nothing), so a change the test saw in noise alone is not taken."""
        w = self.settings.change_window
        pairs = list(self._recent)[-(w - 1):] if w > 1 else []
        if self._last_state is None or len(pairs) < w - 1:
            return True
        states = [p[0] for p in pairs] + [self._last_state]
        targets = [p[0] for p in pairs[1:]] + [self._last_state, x1]
        actions = [p[1] for p in pairs] + [u]
        moved = self.mean.copy()
        moved[self.free] = np.clip(self.mean[self.free] + shift, self.low[self.free],
                                   self.high[self.free])
        n = len(states)
        env = np.concatenate([np.repeat(self.mean[None], n, 0), np.repeat(moved[None], n, 0)])
        x0 = np.tile(np.stack(states), (2, 1))
        us = np.tile(np.stack(actions)[:, None], (2, 1, 1))
        err = self._scaled(np.tile(np.stack(targets), (2, 1))[:, None],
                           self._predict(x0, us, env)) ** 2
        per_transition = err.reshape(2, n, -1).mean(axis=2)
        return bool(np.median(per_transition[1]) < np.median(per_transition[0]))

    def _guard(self, proposal: np.ndarray) -> bool:
        """Whether ``proposal`` predicts the held-back transitions at least as well as ê."""
        s = self.settings
        pairs = list(self._recent)   # the transitions before the newest one, oldest first
        if self._last_state is None or s.guard_window == 0:
            return True
        states = [p[0] for p in pairs] + [self._last_state]
        actions = [p[1] for p in pairs]
        h = min(s.guard_horizon, len(actions))
        if h == 0:
            return True
        starts = list(range(max(0, len(actions) - h - s.guard_window + 1),
                            len(actions) - h + 1))
        x0 = np.stack([states[i] for i in starts])                                # [W, nx]
        us = np.stack([np.stack(actions[i:i + h]) for i in starts])              # [W, h, nu]
        target = np.stack([np.stack(states[i + 1:i + 1 + h]) for i in starts])   # [W, h, nx]
        both = np.stack([self.mean, proposal])
        x0b, usb = np.concatenate([x0, x0]), np.concatenate([us, us])
        env = np.repeat(both, len(starts), axis=0)
        predicted = self._predict(x0b, usb, env)                                 # [2W, h, nx]
        err = self._scaled(np.concatenate([target, target]), predicted) ** 2
        current, candidate = err[:len(starts)].mean(), err[len(starts):].mean()
        return bool(candidate <= current)

    # -- helpers -------------------------------------------------------------------------------
    def _tensor(self, a: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(a, dtype=torch.float32, device=self.model.device)

    def _predict(self, x: np.ndarray, actions: np.ndarray, env: np.ndarray) -> np.ndarray:
        """Rollouts from x [B, nx] under actions [B, h, nu] with z = g(env [B, ne])."""
        z = self.model.encode_env(self._tensor(env))
        out = self.model.rollout(self._tensor(x), self._tensor(actions), z)
        return out.double().cpu().numpy()

    def _scaled(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(a − b) in units of the training state-change spread, angles wrapped."""
        norm = self.model.norm
        diff = norm.layout.difference(torch.as_tensor(a), torch.as_tensor(b))
        return (diff / norm.delta_std.detach().cpu().double()).numpy()
