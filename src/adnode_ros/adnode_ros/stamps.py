"""Stamps and episodes, the ground floor every layer shares (DESIGN.md, "Task geometry").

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
