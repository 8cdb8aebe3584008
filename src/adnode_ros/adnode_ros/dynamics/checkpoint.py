"""One checkpoint format for every model kind.

A checkpoint is a directory holding
    model.pt     the ``state_dict`` only (``torch.save``), normalisation buffers included;
    config.json  {"format_version", "robot", "kind", "model" (ModelConfig), "training"
                 (settings used), "data_digest" (sha256 of the training windows),
                 "normalization" (the statistics, for reading; the weights file is
                 authoritative)}.
``load_model`` reads it with ``torch.load(weights_only=True)`` and raises
:class:`CheckpointError` naming the file and the problem for anything wrong.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch

from adnode_ros.data.windows import WindowSet
from adnode_ros.dynamics.base import DynamicsModel
from adnode_ros.dynamics.config import KINDS, ModelConfig
from adnode_ros.dynamics.registry import build_model, derive_model

FORMAT_VERSION = 1
WEIGHTS_FILE = "model.pt"
CONFIG_FILE = "config.json"


class CheckpointError(ValueError):
    """A checkpoint that is missing, corrupt or does not match what was asked for."""


def windows_digest(windows: WindowSet) -> str:
    """sha256 (hex) over every array of a window set: identifies the training data."""
    h = hashlib.sha256()
    for name in windows.__dataclass_fields__:
        a = np.ascontiguousarray(getattr(windows, name))
        h.update(f"{name}{a.shape}{a.dtype}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def save_model(model: DynamicsModel, path: str | os.PathLike, training: dict[str, Any] | None = None,
               data_digest: str = "") -> Path:
    """Write ``model`` to the directory ``path`` (created if needed); returns the path.

    Files are written to temporary names and renamed, so a killed save never leaves a
    half-written checkpoint under the final names.
    """
    out = Path(path)
    out.mkdir(parents=True, exist_ok=True)
    config = {"format_version": FORMAT_VERSION, "robot": model.robot, "kind": model.kind,
              "model": model.config.to_dict(), "training": training or {},
              "data_digest": data_digest, "normalization": model.norm.as_lists()}
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    tmp_w, tmp_c = out / (WEIGHTS_FILE + ".tmp"), out / (CONFIG_FILE + ".tmp")
    torch.save(state, tmp_w)
    tmp_c.write_text(json.dumps(config, indent=2) + "\n")
    os.replace(tmp_w, out / WEIGHTS_FILE)
    os.replace(tmp_c, out / CONFIG_FILE)
    return out


def read_config(path: str | os.PathLike) -> dict[str, Any]:
    """The parsed ``config.json`` of a checkpoint directory (CheckpointError if unusable)."""
    cfg_file = Path(path) / CONFIG_FILE
    if not Path(path).is_dir():
        raise CheckpointError(f"{path}: not a checkpoint directory (expected {CONFIG_FILE} and "
                              f"{WEIGHTS_FILE} inside)")
    if not cfg_file.is_file():
        raise CheckpointError(f"{cfg_file}: missing")
    try:
        config = json.loads(cfg_file.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CheckpointError(f"{cfg_file}: malformed JSON ({exc})") from exc
    if not isinstance(config, dict):
        raise CheckpointError(f"{cfg_file}: expected a JSON object, got {type(config).__name__}")
    version = config.get("format_version")
    if version != FORMAT_VERSION:
        raise CheckpointError(f"{cfg_file}: format_version {version!r} is not supported "
                              f"(this code reads {FORMAT_VERSION})")
    for key in ("robot", "kind", "model"):
        if key not in config:
            raise CheckpointError(f"{cfg_file}: missing key {key!r}")
    if config["kind"] not in KINDS:
        raise CheckpointError(f"{cfg_file}: unknown model kind {config['kind']!r}; known kinds: "
                              f"{', '.join(KINDS)}")
    return config


def _load_problem(exc: Exception) -> str:
    """One line of what ``torch.load`` disliked; for a refused pickle the refusal itself (e.g.
    "unsupported GLOBAL posix.system"), not torch's advice to load it with weights_only=False."""
    lines = [line.strip() for line in str(exc).strip().splitlines() if line.strip()]
    if lines and lines[0].startswith("Weights only load failed"):
        kept = [line.split("WeightsUnpickler error:")[-1].strip() for line in lines[1:]
                if not line.startswith("Check the documentation")]
        return "refused by torch.load(weights_only=True): " + " ".join(filter(None, kept))[:200]
    return lines[0][:200] if lines else ""


def load_model(path: str | os.PathLike, robot: str | None = None,
               device: str | torch.device = "cpu") -> DynamicsModel:
    """Load a checkpoint directory onto ``device``, in eval mode.

    ``robot``, when given, must match the checkpoint's robot. Raises CheckpointError for
    missing files, corrupt or truncated weights, malformed JSON, unknown kind, wrong robot
    and weights that do not fit the architecture.
    """
    path = Path(path)
    config = read_config(path)
    cfg_file, weights_file = path / CONFIG_FILE, path / WEIGHTS_FILE
    if robot is not None and config["robot"] != robot:
        raise CheckpointError(f"{cfg_file}: checkpoint is for robot {config['robot']!r}, "
                              f"not {robot!r}")
    try:
        model_config = ModelConfig.from_dict(config["model"])
    except (TypeError, ValueError) as exc:
        raise CheckpointError(f"{cfg_file}: bad model config ({exc})") from exc
    if (model_config.kind, model_config.robot) != (config["kind"], config["robot"]):
        raise CheckpointError(f"{cfg_file}: model config says {model_config.kind}/"
                              f"{model_config.robot} but the file says {config['kind']}/"
                              f"{config['robot']}")
    if not weights_file.is_file():
        raise CheckpointError(f"{weights_file}: missing")
    try:
        with warnings.catch_warnings():   # a foreign pickle's protocol: the error says enough
            warnings.filterwarnings("ignore", "Detected pickle protocol", UserWarning)
            state = torch.load(weights_file, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises RuntimeError, EOFError, pickle errors, ...
        raise CheckpointError(f"{weights_file}: corrupt or truncated weights file, or not a "
                              f"plain tensor state_dict ({type(exc).__name__}: "
                              f"{_load_problem(exc)})") from exc
    if not isinstance(state, dict):
        raise CheckpointError(f"{weights_file}: expected a state_dict, got "
                              f"{type(state).__name__}")
    model = build_model(model_config)
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        raise CheckpointError(f"{weights_file}: weights do not fit the {model_config.kind} "
                              f"architecture in {CONFIG_FILE} ({exc})") from exc
    return model.to(device).eval()


def save_with_decoding(path: str | os.PathLike, decoding: str, out: str | os.PathLike) -> Path:
    """A copy of the checkpoint ``path`` at ``out`` whose history latent is decoded by
    ``decoding`` (``raw`` / ``nearest``; the weights and the latent support unchanged, the
    training record kept with ``derived_from``). Raises CheckpointError when the kind has no
    decodable latent or the checkpoint stores no latent support."""
    source = load_model(path)
    config = read_config(path)
    try:
        copy = derive_model(source, source.kind, latent_decoding=decoding)
    except ValueError as exc:
        raise CheckpointError(f"{Path(path) / CONFIG_FILE}: {exc}") from exc
    training = {**config.get("training", {}), "derived_from": str(path),
                "latent_decoding": decoding}
    return save_model(copy, out, training=training, data_digest=config.get("data_digest", ""))


def decoding_digest(config: dict[str, Any]) -> str:
    """"" for the raw decoding, else a text naming the decoding and its latent support: what
    an evaluation's episode key adds to the weights' digest."""
    model = config.get("model", {})
    decoding = model.get("latent_decoding", "raw")
    if decoding == "raw":
        return ""
    return json.dumps({"latent_decoding": decoding,
                       "latent_anchors": model.get("latent_anchors", [])}, sort_keys=True)
