"""Stamps, episodes, command staleness and callback timing, the ground floor every layer
shares (docs/architecture.md, "Task geometry").

Stamps are integer nanoseconds. A stamp gap longer than :data:`EPISODE_GAP_STEPS` control
periods starts an episode (the latent node, the state estimator, the datasets); collections
leave :data:`EPISODE_GAP_S` of sim time between one trajectory's last state and the next one's
first, so every reader sees the boundary.
"""

import time
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager

#: Nanoseconds per second.
NS_PER_S = 1_000_000_000
#: A stamp gap longer than this many control periods starts an episode.
EPISODE_GAP_STEPS = 3
#: Sim time between one collected trajectory's last state and the next one's first, s.
EPISODE_GAP_S = 1.0
#: Durations a :class:`TimingWindow` keeps (the nodes' /diagnostics summarise these).
TIMING_WINDOW = 100


class StalenessWatchdog:
    """How old the newest input is (a clock in ns) against ``timeout_s``: :meth:`stale` at
    every check while it is too old (the planner's odometry in realtime mode), :meth:`expired`
    once per silence (the commands of the bridge's realtime mode and of the Sphero driver,
    which apply the safe command then). A clock that went back (sim time restarted) restarts
    the wait."""

    def __init__(self, timeout_s: float) -> None:
        self.timeout_ns = round(timeout_s * NS_PER_S)
        self.last_ns: int | None = None
        self.expirations = 0

    def heard(self, t_ns: int) -> None:
        """An input of time ``t_ns`` (an arrival time or a stamp) came; the newest counts."""
        self.last_ns = t_ns if self.last_ns is None else max(self.last_ns, t_ns)

    def age_s(self, now_ns: int) -> float | None:
        """Seconds since the newest input (None before the first)."""
        return None if self.last_ns is None else (now_ns - self.last_ns) / NS_PER_S

    def stale(self, now_ns: int) -> bool:
        """Whether the newest input is older than the timeout (never before the first)."""
        if self.last_ns is None:
            return False
        if now_ns < self.last_ns:
            self.last_ns = now_ns
            return False
        return now_ns - self.last_ns > self.timeout_ns

    def expired(self, now_ns: int) -> bool:
        """True exactly once per silence longer than the timeout (then it waits for the next
        input)."""
        if not self.stale(now_ns):
            return False
        self.last_ns = None
        self.expirations += 1
        return True


class TimingWindow:
    """The last :data:`TIMING_WINDOW` durations (s) of one callback or computation, summarised
    as ``<name>_mean_ms`` / ``<name>_max_ms`` diagnostics values."""

    def __init__(self, name: str, size: int = TIMING_WINDOW) -> None:
        self.name = name
        self.samples: deque[float] = deque(maxlen=size)

    def add(self, seconds: float) -> None:
        self.samples.append(seconds)

    @contextmanager
    def timed(self) -> Iterator[None]:
        """Adds the wall time of the ``with`` block (also when it raises)."""
        start = time.perf_counter()
        try:
            yield
        finally:
            self.add(time.perf_counter() - start)

    def values(self) -> dict[str, str]:
        """{name_mean_ms, name_max_ms} (2 decimals); empty before the first sample."""
        if not self.samples:
            return {}
        mean_s = sum(self.samples) / len(self.samples)
        return {f"{self.name}_mean_ms": f"{1e3 * mean_s:.2f}",
                f"{self.name}_max_ms": f"{1e3 * max(self.samples):.2f}"}
