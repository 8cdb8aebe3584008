"""Training: AD-NODE Phase 1 (curriculum 1 → H) and Phase 2, the baselines, online learning
(both forms of the paper), settings and loss plots.

    settings = TrainSettings.for_profile("diffdrive", "adnode_p2", "quick")
    model, history = train_model("adnode_p2", "diffdrive", train_w, val_w, settings, seed=0)
    plot_losses(history, "losses.png")
"""

from adnode_ros.training.online.latent_regression import (
    LatentRegressionUpdater,
    OnlineSettings,
    ReplayBuffer,
)
from adnode_ros.training.plots import plot_losses
from adnode_ros.training.settings import PROFILES, TrainSettings
from adnode_ros.training.train import train_model

__all__ = [
    "PROFILES",
    "LatentRegressionUpdater",
    "OnlineSettings",
    "ReplayBuffer",
    "TrainSettings",
    "plot_losses",
    "train_model",
]
