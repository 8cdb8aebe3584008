"""The one training entry point for every model kind."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from adnode_ros.data.windows import WindowSet
from adnode_ros.dynamics.base import DynamicsModel
from adnode_ros.dynamics.config import default_config
from adnode_ros.dynamics.registry import build_model, derive_model
from adnode_ros.robots.spec import RobotSpec
from adnode_ros.training.baselines import train_jointly, train_mlp_phase2
from adnode_ros.training.loop import LossHistory, WindowTensors
from adnode_ros.training.phase1 import train_rollout_curriculum
from adnode_ros.training.phase2 import train_phase2
from adnode_ros.training.settings import TrainSettings

#: The kinds a Phase 2 / fixed model may start from.
PHASE1_OF = {"adnode_p2": ("adnode_p1", "fixed_node"), "fixed_node": ("adnode_p1", "fixed_node"),
             "mlp_p2": ("mlp_p1",)}


def train_model(kind: str, robot: str | RobotSpec, train_windows: WindowSet,
                val_windows: WindowSet, settings: TrainSettings, seed: int,
                progress: bool = True, phase1_model: DynamicsModel | None = None,
                regression_windows: tuple[WindowSet, WindowSet] | None = None
                ) -> tuple[DynamicsModel, LossHistory]:
    """Train a model of ``kind`` for ``robot`` on windows (``make_windows(trajs, M, H)`` with
    H ≥ ``settings.window_horizon()``); returns the model (eval mode, on ``settings.device``)
    and its per-epoch losses (``"<stage>/<series>"`` -> values).

    adnode_p1 / mlp_p1 / cadm / meta train from scratch. adnode_p2 and mlp_p2 start from
    ``phase1_model`` (adnode_p1 / mlp_p1), which is trained first when None. fixed_node is the
    adnode_p1 network relabelled (``phase1_model`` copied, or trained first). Seeds torch and
    numpy with ``seed``; ``torch.set_num_threads`` is the caller's business.

    ``regression_windows`` (train, validation) are the history windows adnode_p2 and mlp_p2
    regress their latent on (``make_windows(trajs, M, 1)``: every step with a full history);
    default the prediction windows. Their ``val_full`` stays on ``val_windows``.
    """
    name = robot.name if isinstance(robot, RobotSpec) else robot
    if (settings.kind, settings.robot) != (kind, name):
        raise ValueError(f"settings are for {settings.kind}/{settings.robot}, not {kind}/{name}")
    for label, w in (("train", train_windows), ("validation", val_windows)):
        if len(w) == 0:
            raise ValueError(f"{label} windows are empty")
        if w.future.shape[1] < settings.window_horizon():
            raise ValueError(f"{kind} needs windows with {settings.window_horizon()} future "
                             f"steps; the {label} windows hold {w.future.shape[1]}")
    torch.manual_seed(seed)
    np.random.seed(seed)
    generator = torch.Generator().manual_seed(seed)
    device = torch.device(settings.device)
    train = WindowTensors.from_windows(train_windows, device)
    val = WindowTensors.from_windows(val_windows, device)
    history: LossHistory = {}

    if kind in PHASE1_OF:
        if phase1_model is None:
            base_kind = PHASE1_OF[kind][0]
            base_settings = replace(settings, kind=base_kind)
            phase1_model = _train_from_scratch(base_kind, base_settings, train, train_windows,
                                               val, generator, history, progress)
        elif phase1_model.kind not in PHASE1_OF[kind] or phase1_model.robot != name:
            raise ValueError(f"{kind} must start from a {'/'.join(PHASE1_OF[kind])} model for "
                             f"{name}, got {phase1_model.kind}/{phase1_model.robot}")
        phase1_model = derive_model(phase1_model, phase1_model.kind, device)  # a copy
        if kind == "fixed_node":
            model = derive_model(phase1_model, "fixed_node", device)
        else:
            reg_train, reg_val = train, val
            if regression_windows is not None:
                reg_train, reg_val = (WindowTensors.from_windows(w, device)
                                      for w in regression_windows)
            fit = train_phase2 if kind == "adnode_p2" else train_mlp_phase2
            stage = settings.phase2 if kind == "adnode_p2" else settings.mlp_p2
            model = fit(phase1_model, reg_train, reg_val, stage, generator, history, progress,
                        decoding=settings.latent_decoding, val_rollout=val)
    else:
        model = _train_from_scratch(kind, settings, train, train_windows, val, generator,
                                    history, progress)
    return model.eval(), history


def _train_from_scratch(kind: str, settings: TrainSettings, train: WindowTensors,
                        train_windows: WindowSet, val: WindowTensors,
                        generator: torch.Generator, history: LossHistory,
                        progress: bool) -> DynamicsModel:
    """adnode_p1, mlp_p1, cadm or meta from a fresh initialisation."""
    model = build_model(default_config(settings.robot, kind, settings.nz, settings.solver),
                        settings.device)
    if train_windows.history.shape[1] != model.history_len:
        raise ValueError(f"{kind} for {settings.robot} needs windows with M = "
                         f"{model.history_len} history pairs, got {train_windows.history.shape[1]}")
    model.fit_normalization(train_windows)
    if kind == "adnode_p1":
        s = settings.phase1
        train_rollout_curriculum(model, train, val, s.curriculum, s.epochs_per_stage,
                                 s.batch_size, s.lr_start, s.lr_end, generator, history,
                                 "phase1", progress)
    elif kind == "mlp_p1":
        s = settings.mlp_p1
        train_rollout_curriculum(model, train, val, (s.horizon,), s.epochs, s.batch_size, s.lr,
                                 s.lr, generator, history, "mlp_p1", progress)
    elif kind in ("cadm", "meta"):
        train_jointly(model, train, val, getattr(settings, kind), generator, history, progress)
    else:
        raise ValueError(f"{kind} is not trained from scratch")
    return model
