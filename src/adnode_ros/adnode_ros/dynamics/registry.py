"""Build a model of any kind from its :class:`ModelConfig`."""

from __future__ import annotations

import torch

from adnode_ros.dynamics.base import DynamicsModel
from adnode_ros.dynamics.baselines import CaDMDynamics, MetaDynamics, MLPDynamics
from adnode_ros.dynamics.config import ModelConfig, default_config
from adnode_ros.dynamics.node import NodeDynamics

MODEL_CLASSES: dict[str, type[DynamicsModel]] = {
    "mlp_p1": MLPDynamics, "mlp_p2": MLPDynamics, "cadm": CaDMDynamics, "meta": MetaDynamics,
    "fixed_node": NodeDynamics, "adnode_p1": NodeDynamics, "adnode_p2": NodeDynamics,
}


def build_model(config: ModelConfig, device: str | torch.device = "cpu") -> DynamicsModel:
    """A freshly initialised model (float32, on ``device``, normalisation not yet fitted)."""
    return MODEL_CLASSES[config.kind](config).to(device)


def create_model(robot: str, kind: str, nz: int = 8, solver: str = "euler",
                 device: str | torch.device = "cpu") -> DynamicsModel:
    """``build_model(default_config(robot, kind, nz, solver), device)``."""
    return build_model(default_config(robot, kind, nz, solver), device)
