"""Build a model of any kind from its :class:`ModelConfig`."""

from __future__ import annotations

from dataclasses import replace

import torch

from adnode_ros.dynamics.base import DynamicsModel
from adnode_ros.dynamics.baselines import CaDMDynamics, MetaDynamics, MLPDynamics
from adnode_ros.dynamics.config import DECODABLE_KINDS, ModelConfig, default_config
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


def derive_model(model: DynamicsModel, kind: str, device: str | torch.device | None = None,
                 **config_changes) -> DynamicsModel:
    """A model of ``kind`` starting from ``model``'s weights: every submodule the two share
    (state/main net, encoders, normalisation) is copied; a submodule only the new kind has
    (e.g. adnode_p2's adaptive module) is freshly initialised.

    Used for adnode_p1 → adnode_p2 / fixed_node and mlp_p1 → mlp_p2, and (same kind, with
    ``config_changes`` such as ``latent_decoding``) for a copy with another setting. A kind
    without a decodable latent gets the ``raw`` decoding. Raises ValueError when the two kinds
    share no architecture.
    """
    if kind not in DECODABLE_KINDS:
        config_changes.setdefault("latent_decoding", "raw")
    config = replace(model.config, kind=kind, **config_changes)
    if MODEL_CLASSES[kind] is not MODEL_CLASSES[model.kind]:
        raise ValueError(f"cannot derive a {kind!r} model from a {model.kind!r} model")
    new = build_model(config, device or model.device)
    result = new.load_state_dict(model.state_dict(), strict=False)
    if result.unexpected_keys:
        own = {k.split(".")[0] for k in result.unexpected_keys}
        raise ValueError(f"{model.kind} -> {kind}: weights of {sorted(own)} have no place in "
                         f"a {kind} model")
    return new
