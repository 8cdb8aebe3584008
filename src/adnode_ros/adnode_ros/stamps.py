"""Stamps, episodes and command staleness, the ground floor every layer shares (DESIGN.md,
"Task geometry").

Stamps are integer nanoseconds. A stamp gap longer than :data:`EPISODE_GAP_STEPS` control
periods starts an episode (the latent node, the state estimator, the datasets); collections
leave :data:`EPISODE_GAP_S` of sim time between one trajectory's last state and the next one's
first, so every reader sees the boundary.
"""

#: Nanoseconds per second.
NS_PER_S = 1_000_000_000
#: A stamp gap longer than this many control periods starts an episode.
EPISODE_GAP_STEPS = 3
#: Sim time between one collected trajectory's last state and the next one's first, s.
EPISODE_GAP_S = 1.0


class CommandWatchdog:
    """Says once when the newest command is older than ``timeout_s`` (clock in ns): the
    bridge's realtime mode and the Sphero driver apply the safe command then."""

    def __init__(self, timeout_s: float) -> None:
        self.timeout_ns = round(timeout_s * NS_PER_S)
        self.last_ns: int | None = None
        self.expirations = 0

    def command(self, now_ns: int) -> None:
        """A command arrived at ``now_ns``."""
        self.last_ns = now_ns

    def expired(self, now_ns: int) -> bool:
        """True exactly once per silence longer than the timeout; a clock that went back
        (sim time restarted) restarts the wait."""
        if self.last_ns is None:
            return False
        if now_ns < self.last_ns:
            self.last_ns = now_ns
            return False
        if now_ns - self.last_ns <= self.timeout_ns:
            return False
        self.last_ns = None
        self.expirations += 1
        return True
