"""Episode boundaries from stamps (docs/architecture.md, "Episodes"): sim time never rewinds, and
every
consumer treats a stamp gap > 3·dt as the start of a new episode."""

from __future__ import annotations

from adnode_ros.stamps import EPISODE_GAP_STEPS, NS_PER_S


class EpisodeTracker:
    """Follows the stamps of one stream and says when an episode starts.

    Args:
        dt: control period, s.
    """

    def __init__(self, dt: float) -> None:
        self.step_ns = round(dt * NS_PER_S)
        self.gap_ns = EPISODE_GAP_STEPS * self.step_ns
        #: Episodes seen so far; the current one is ``episodes - 1``.
        self.episodes = 0
        #: Stamp (ns) of the current episode's first message; None before any.
        self.start_ns: int | None = None
        self.latest_ns: int | None = None

    @property
    def episode(self) -> int:
        """Index of the current episode (0 for the first), −1 before any stamp."""
        return self.episodes - 1

    def observe(self, stamp_ns: int) -> bool:
        """Take a stamp (ns) no older than the latest; True when it starts a new episode."""
        new = self.latest_ns is None or stamp_ns - self.latest_ns > self.gap_ns
        if new:
            self.episodes += 1
            self.start_ns = stamp_ns
        self.latest_ns = stamp_ns if self.latest_ns is None else max(self.latest_ns, stamp_ns)
        return new

    def time_s(self, stamp_ns: int) -> float:
        """Seconds from the current episode's start to ``stamp_ns`` (0 before any stamp)."""
        return 0.0 if self.start_ns is None else (stamp_ns - self.start_ns) / NS_PER_S

    def steps(self, stamp_ns: int) -> int:
        """Control steps from the current episode's start to ``stamp_ns``."""
        return 0 if self.start_ns is None else round((stamp_ns - self.start_ns) / self.step_ns)
