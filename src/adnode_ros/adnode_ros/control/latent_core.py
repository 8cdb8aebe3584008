"""The latent-inference node's logic without ROS: pair odometry with the applied commands by
stamp, keep the episode's state-action history, and compute one latent z̃ per odometry stamp.

Pairing: ``/cmd_applied`` stamped s carries the action applied in the state stamped s, so the
pair (x_s, u_s) forms once both have arrived. The latent for the odometry stamped k reads the
last M pairs stamped before k (x_{k−M}, u_{k−M}) … (x_{k−1}, u_{k−1}), as the training windows
do (data/windows.py). It is computed once the previous step's pair is resolved (its applied
command has arrived) and, for the privileged kinds, the environment factors it needs are there,
or when ``pair_wait_s`` (wall clock) has passed, so every odometry message gets its latent even
when a message is lost.

Where z̃ comes from: ``model.latent`` given every input there is (the M pairs, e_k, e₀ of the
episode's first state), which reads the one its kind needs and decodes it as the checkpoint
says; a history latent is zeros while fewer than M pairs precede the stamp; a held latent (the
fixed NODE's g(e₀)) is computed once per episode. Every kind reports ``history_complete`` from
the pair count, so every model takes the same M warm-up actions (docs/architecture.md).

Each stamp is answered once: a repeated stamp returns the stored latent; an older one is
rejected. A stamp whose latent could not be computed (a privileged kind whose factors had not
come within ``pair_wait_s``) is retried when its factors arrive later or its odometry is
re-published (lock-step), so a late first label cannot stall a lock-step graph whose planner
waits for the first latent. A stamp gap > 3·dt starts an episode: history, e₀ and pending
pairs are cleared.

Online learning form (b): every (x_k, u_k, x_{k+1}) after M contiguous pairs is handed to
``on_sample`` (the background estimator of the factors); :meth:`LatentCore.use_latent` sets the
z̃ = g(ê) it offers, which every later latent is (the history then only sets
``history_complete``).
"""

from __future__ import annotations

from collections import OrderedDict, deque
from collections.abc import Callable
from dataclasses import dataclass
from itertools import pairwise

import numpy as np
import torch

from adnode_ros.control.episodes import EpisodeTracker
from adnode_ros.dynamics.base import DynamicsModel
from adnode_ros.settings import setting

#: Stamps of env factors and applied commands kept for pairing (a few seconds of steps).
PAIRING_MEMORY = 64
#: Event names (diagnostics counters).
EVENT_PUBLISHED, EVENT_REPUBLISHED, EVENT_OUT_OF_ORDER = "published", "republished", "out_of_order"
EVENT_NON_FINITE, EVENT_TIMED_OUT, EVENT_NO_ENV = "non_finite", "pair_timed_out", "no_env_factors"
EVENTS = (EVENT_PUBLISHED, EVENT_REPUBLISHED, EVENT_OUT_OF_ORDER, EVENT_NON_FINITE,
          EVENT_TIMED_OUT, EVENT_NO_ENV)


@dataclass(frozen=True)
class LatentNodeSettings:
    """Parameters of the ``latent_inference`` node (online learning: ``online_learning.*``)."""

    model_path: str = setting("", "checkpoint directory of the dynamics model "
                              "(models/<robot>/<kind>)")
    robot: str = setting("diffdrive", "platform the checkpoint must be for: diffdrive | "
                         "quadrotor | msd")
    device: str = setting("cpu", "torch device: cpu | cuda")
    threads: int = setting(1, "torch intra-op threads")
    pair_wait_s: float = setting(0.5, "wall s to wait for the previous step's /cmd_applied (and "
                                 "this step's /sim/env_factors) before publishing anyway")
    stored_latents: int = setting(32, "latents kept to re-publish repeated stamps")

    def __post_init__(self) -> None:
        if self.threads < 1 or self.stored_latents < 1:
            raise ValueError("threads and stored_latents must be >= 1")
        if self.pair_wait_s <= 0.0:
            raise ValueError(f"pair_wait_s must be > 0, got {self.pair_wait_s}")


@dataclass(frozen=True)
class Latent:
    """The latent of one odometry stamp (ns): z [nz] and whether M pairs preceded it."""

    stamp_ns: int
    z: np.ndarray
    history_complete: bool


@dataclass(frozen=True)
class OnlineSample:
    """One form-(b) observation: x_k [nx], u_k [nu], x_{k+1} [nx]."""

    state: np.ndarray
    action: np.ndarray
    next_state: np.ndarray


class LatentCore:
    """Pairs, history and latents of one stream (module docstring).

    Args:
        model: the dynamics model (``model.latent`` picks the input its kind reads).
        pair_wait_s: wall s a latent waits for its inputs before it is computed anyway.
        stored_latents: latents kept to answer repeated stamps.
        on_sample: called with every contiguous :class:`OnlineSample` (online learning).
        encode: computes z [nz] from the input the model's latent reads (default
            :meth:`encode_now`; a batched evaluation passes ``LatentBatch.defer``, whose array
            is filled by one batched call before the latent is read).
    """

    def __init__(self, model: DynamicsModel, pair_wait_s: float = 0.5,
                 stored_latents: int = 32,
                 on_sample: Callable[[OnlineSample], None] | None = None,
                 encode: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        self.model = model
        self.encode = encode or self.encode_now
        self.spec = model.spec
        self.m = model.history_len
        self.pair_wait_s = pair_wait_s
        self.on_sample = on_sample
        self.episodes = EpisodeTracker(self.spec.dt)
        self.counts = {e: 0 for e in EVENTS}
        self._stored: OrderedDict[int, Latent] = OrderedDict()
        self._stored_max = stored_latents
        self._applied: OrderedDict[int, np.ndarray] = OrderedDict()
        self._env: OrderedDict[int, np.ndarray] = OrderedDict()
        self._states: OrderedDict[int, np.ndarray] = OrderedDict()
        #: (stamp, state [nx], action [nu]) of the episode, oldest first.
        self._pairs: deque[tuple[int, np.ndarray, np.ndarray]] = deque(maxlen=self.m + 1)
        self._pairs_in_episode = 0
        self._env0: np.ndarray | None = None
        #: The episode's latent once computed, for a model whose latent is held (g(e₀)).
        self._held: np.ndarray | None = None
        self._prev_stamp: int | None = None
        self._pending: tuple[int, float] | None = None   # (stamp, wall s when it arrived)
        #: The newest stamp whose latent could not be computed (no env factors yet).
        self._failed_ns: int | None = None
        self._sampled_ns: int | None = None
        #: Online form (b)'s latent g(ê), once set (:meth:`use_latent`).
        self._estimated: np.ndarray | None = None

    # -- inputs ---------------------------------------------------------------------------
    def add_odometry(self, stamp_ns: int, state: np.ndarray, now_s: float) -> list[Latent]:
        """Odometry stamped ``stamp_ns`` in ``state`` [nx] at wall time ``now_s``; returns the
        latents to publish now (the stored one for a repeated stamp)."""
        if stamp_ns in self._stored:
            self.counts[EVENT_REPUBLISHED] += 1
            return [self._stored[stamp_ns]]
        if stamp_ns == self._failed_ns and self._pending is None:
            return self._retry(now_s)   # a re-published step that got no latent yet
        latest = self.episodes.latest_ns
        if latest is not None and stamp_ns <= latest:
            self.counts[EVENT_OUT_OF_ORDER] += 1
            return []
        out = self._flush()   # a pending latent is answered before a newer stamp
        if self.episodes.observe(stamp_ns):
            self._start_episode()
        state = np.asarray(state, dtype=float)
        if state.shape == (self.spec.nx,) and np.all(np.isfinite(state)):
            self._remember(self._states, stamp_ns, state)
            if stamp_ns in self._applied:
                self._pair(stamp_ns)
            self._sample(stamp_ns)
        else:
            self.counts[EVENT_NON_FINITE] += 1
        self._pending = (stamp_ns, now_s)
        return out + self.poll(now_s)

    def add_applied(self, stamp_ns: int, action: np.ndarray, now_s: float) -> list[Latent]:
        """The action [nu] applied in the state stamped ``stamp_ns``."""
        action = np.asarray(action, dtype=float)
        if action.shape != (self.spec.nu,) or not np.all(np.isfinite(action)):
            self.counts[EVENT_NON_FINITE] += 1
            return self.poll(now_s)
        self._remember(self._applied, stamp_ns, action)
        self._pair(stamp_ns)
        return self.poll(now_s)

    def add_env(self, stamp_ns: int, env: np.ndarray, now_s: float) -> list[Latent]:
        """The environment factors [ne] at the state stamped ``stamp_ns`` (privileged)."""
        env = np.asarray(env, dtype=float)
        if env.shape == (self.spec.ne,) and np.all(np.isfinite(env)):
            self._remember(self._env, stamp_ns, env)
            if self._env0 is None and stamp_ns == self.episodes.start_ns:
                self._env0 = env
            if stamp_ns == self._failed_ns and self._pending is None:
                return self._retry(now_s)   # the factors a failed latent waited for
        return self.poll(now_s)

    def poll(self, now_s: float) -> list[Latent]:
        """The pending latent, if its inputs are there or its wait is over."""
        if self._pending is None:
            return []
        stamp, arrived_s = self._pending
        if self._inputs_ready(stamp):
            return self._flush()
        if now_s - arrived_s >= self.pair_wait_s:
            self.counts[EVENT_TIMED_OUT] += 1
            return self._flush()
        return []

    def use_latent(self, z: np.ndarray) -> None:
        """From now on every latent is ``z`` [nz] (online form (b)'s g(ê))."""
        z = np.asarray(z, dtype=float)
        if z.shape != (self.model.nz,) or not np.all(np.isfinite(z)):
            raise ValueError(f"latent must be {self.model.nz} finite values, got {z.tolist()}")
        self._estimated = z

    # -- internals --------------------------------------------------------------------------
    def _retry(self, now_s: float) -> list[Latent]:
        """Pend the failed stamp again (it is the newest: a newer one clears it)."""
        self._pending = (self._failed_ns, now_s)
        return self.poll(now_s)

    def _remember(self, table: OrderedDict, stamp_ns: int, value: np.ndarray) -> None:
        table[stamp_ns] = value
        while len(table) > PAIRING_MEMORY:
            table.popitem(last=False)

    def _start_episode(self) -> None:
        self._failed_ns = None
        self._pairs.clear()
        self._pairs_in_episode = 0
        self._env0 = None
        self._held = None
        self._prev_stamp = None
        self._states.clear()
        start = self.episodes.start_ns
        if start in self._env:
            self._env0 = self._env[start]

    def _pair(self, stamp_ns: int) -> None:
        """Form the pair (x_s, u_s) once both are known, in stamp order, once."""
        start = self.episodes.start_ns
        if stamp_ns not in self._states or start is None or stamp_ns < start \
                or (self._pairs and stamp_ns <= self._pairs[-1][0]):
            return
        self._pairs.append((stamp_ns, self._states[stamp_ns], self._applied[stamp_ns]))
        self._pairs_in_episode += 1
        self._sample(stamp_ns + self.episodes.step_ns)

    def _sample(self, next_stamp_ns: int) -> None:
        """Hand (x_k, u_k, x_{k+1}) to ``on_sample`` once the M + 1 pairs to k are contiguous."""
        if self.on_sample is None or len(self._pairs) < self.m + 1 \
                or next_stamp_ns not in self._states:
            return
        stamps = [p[0] for p in self._pairs]
        step = self.episodes.step_ns
        if next_stamp_ns - stamps[-1] != step or any(b - a != step
                                                     for a, b in pairwise(stamps)):
            return
        if self._sampled_ns is not None and stamps[-1] <= self._sampled_ns:
            return
        self._sampled_ns = stamps[-1]
        _, state, action = self._pairs[-1]
        self.on_sample(OnlineSample(state, action, self._states[next_stamp_ns]))

    def _inputs_ready(self, stamp_ns: int) -> bool:
        prev = self._prev_stamp
        # the previous step's applied command: resolved when its pair formed or it never had
        # a (finite) state to pair with
        prev_done = prev is None or prev == stamp_ns or prev not in self._states \
            or prev in self._applied   # (prev == stamp_ns: a retry of a failed latent)
        # the history is always there (zeros while incomplete); factors only once they came
        return prev_done and self.model.latent_input(
            history=True, env=self._env.get(stamp_ns), env0=self._env0) is not None

    def _history(self, stamp_ns: int) -> tuple[np.ndarray, bool]:
        """The M pairs stamped before ``stamp_ns`` [≤M, nx+nu] and whether they are M of this
        episode."""
        before = [np.concatenate([s, a]) for t, s, a in self._pairs if t < stamp_ns][-self.m:]
        complete = self._pairs_in_episode >= self.m and len(before) == self.m
        return np.array(before).reshape(len(before), self.spec.nx + self.spec.nu), complete

    def history(self, stamp_ns: int) -> np.ndarray | None:
        """The M (state, action) pairs the latent of ``stamp_ns`` reads [M, nx+nu], or None
        while fewer than M of this episode precede it."""
        history, complete = self._history(stamp_ns)
        return history if complete else None

    def _flush(self) -> list[Latent]:
        if self._pending is None:
            return []
        stamp, _ = self._pending
        self._pending = None
        self._prev_stamp = stamp
        latent = self._compute(stamp)
        if latent is None:
            self.counts[EVENT_NO_ENV] += 1
            self._failed_ns = stamp
            return []
        if self._failed_ns is not None and self._failed_ns <= stamp:
            self._failed_ns = None
        self._stored[stamp] = latent
        while len(self._stored) > self._stored_max:
            self._stored.popitem(last=False)
        self.counts[EVENT_PUBLISHED] += 1
        return [latent]

    def _compute(self, stamp_ns: int) -> Latent | None:
        """z̃ for ``stamp_ns``; None when a privileged kind has no env factors to encode."""
        history, complete = self._history(stamp_ns)
        if self._estimated is not None:
            return Latent(stamp_ns, self._estimated.copy(), complete)
        if self._held is not None:
            return Latent(stamp_ns, self._held.copy(), complete)
        env = self._env.get(stamp_ns)
        if env is None and self._env:
            env = next(reversed(self._env.values()))   # the newest factors known
        given = self.model.latent_input(history=history if complete else None, env=env,
                                        env0=self._env0)
        if given is None:
            # a history latent before M pairs is zeros (the planner warms up); a privileged
            # one without factors cannot be computed
            return Latent(stamp_ns, np.zeros(self.model.nz), False) \
                if self.model.uses_history else None
        z = self.encode(given)
        if self.model.latent_is_held:
            self._held = z
        return Latent(stamp_ns, z, complete)

    def encode_now(self, given: np.ndarray) -> np.ndarray:
        """z [nz] of the one input the model's latent reads (``latent_input``)."""
        with torch.no_grad():
            x = torch.as_tensor(given, dtype=self.model.dtype, device=self.model.device)[None]
            z = self.model.latent_of(x)
        return z[0].detach().cpu().double().numpy()


class LatentBatch:
    """One batched ``model.latent`` call for the latents several :class:`LatentCore` s (one
    per episode of a batch) computed this step: :meth:`defer` is their ``encode``; it returns
    an array that :meth:`run` fills in place (every such latent is read only after ``run``)."""

    def __init__(self, model: DynamicsModel) -> None:
        self.model = model
        self._inputs: list[np.ndarray] = []
        self._outputs: list[np.ndarray] = []

    def defer(self, given: np.ndarray) -> np.ndarray:
        """A zero z [nz] to be filled by :meth:`run` from ``given``."""
        out = np.zeros(self.model.nz)
        self._inputs.append(np.asarray(given, dtype=float))
        self._outputs.append(out)
        return out

    def run(self) -> int:
        """Compute every deferred latent in one call; returns how many."""
        n = len(self._inputs)
        if n:
            with torch.no_grad():
                x = torch.as_tensor(np.stack(self._inputs), dtype=self.model.dtype,
                                    device=self.model.device)
                z = self.model.latent_of(x)
            for out, row in zip(self._outputs, z.detach().cpu().double().numpy(), strict=True):
                out[:] = row
        self._inputs.clear()
        self._outputs.clear()
        return n
