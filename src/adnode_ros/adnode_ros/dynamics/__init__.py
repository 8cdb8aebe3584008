"""Dynamics models behind one interface (``encode_env``, ``encode_history``, ``step``,
``rollout``; see :mod:`adnode_ros.dynamics.base`) and their checkpoint format.

    create_model("diffdrive", "adnode_p1")          the paper's architecture, untrained
    save_model(model, "models/diffdrive/adnode_p1")  directory with model.pt + config.json
    load_model("models/diffdrive/adnode_p1", robot="diffdrive", device="cuda")
"""

from adnode_ros.dynamics.base import DynamicsModel, MissingEncoderError
from adnode_ros.dynamics.checkpoint import (
    CheckpointError,
    decoding_digest,
    load_model,
    read_config,
    save_model,
    save_with_decoding,
    windows_digest,
)
from adnode_ros.dynamics.config import KINDS, LATENT_SOURCE, ModelConfig, default_config
from adnode_ros.dynamics.registry import build_model, create_model, derive_model

__all__ = [
    "KINDS",
    "LATENT_SOURCE",
    "CheckpointError",
    "DynamicsModel",
    "MissingEncoderError",
    "ModelConfig",
    "build_model",
    "create_model",
    "decoding_digest",
    "default_config",
    "derive_model",
    "load_model",
    "read_config",
    "save_model",
    "save_with_decoding",
    "windows_digest",
]
