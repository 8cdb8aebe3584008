"""``adnode train``: read bags, cut windows, train the requested kinds and write checkpoints.

    train_kinds("diffdrive", ["adnode_p1", "adnode_p2"], ["bags/diffdrive_train"],
                "models/diffdrive", profile="quick", seed=0)

Each kind lands in ``<out>/<kind>/`` (model.pt + config.json, the checkpoint format of
dynamics/checkpoint.py) with ``losses.png``. Kinds that build on a Phase 1 model (adnode_p2 and
fixed_node on adnode_p1, mlp_p2 on mlp_p1) reuse the one trained in the same call, or the
checkpoint already in ``<out>``, so every variant shares one state net.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import torch

from adnode_ros.data.dataset import read_trajectories, split_for_training
from adnode_ros.data.windows import make_windows
from adnode_ros.dynamics import KINDS, DynamicsModel, load_model, save_model, windows_digest
from adnode_ros.robots import get_robot
from adnode_ros.training.plots import plot_losses
from adnode_ros.training.settings import TrainSettings
from adnode_ros.training.train import PHASE1_OF, train_model

#: Order in which kinds are trained so that Phase 1 models exist before their dependants.
TRAIN_ORDER = ("adnode_p1", "fixed_node", "adnode_p2", "mlp_p1", "mlp_p2", "cadm", "meta")
#: Kinds whose (second-phase) loss regresses a latent from the history alone: trained on every
#: history window of each trajectory; the others on the prediction windows their loss needs.
REGRESSION_KINDS = ("adnode_p2", "mlp_p2")


@dataclass(frozen=True)
class TrainRecord:
    """What one trained kind reports: where it went, how long it took, its data and epochs,
    and its multi-step validation position RMSE at the last prediction step (m)."""

    kind: str
    path: Path
    seconds: float
    train_windows: int
    val_windows: int
    epochs: int
    val_rmse_position: float


def _epochs(history: dict[str, list[float]]) -> int:
    stages = {k.split("/")[0] for k in history}
    return sum(len(history.get(f"{s}/train", [])) for s in stages)


def train_kinds(robot: str, kinds: list[str], bags: list[str | Path], out_dir: str | Path,
                profile: str = "full", seed: int = 0, val_fraction: float = 0.2,
                device: str = "cpu", state_topic: str = "/sim/ground_truth",
                env_topic: str = "/sim/env_factors", progress: bool = True,
                latent_decoding: str | None = None, split_seed: int | None = None
                ) -> list[TrainRecord]:
    """Train ``kinds`` for ``robot`` on ``bags`` into ``out_dir`` (see module docstring).
    ``seed`` seeds the networks and batches, ``split_seed`` (default ``seed``) the validation
    split; ``latent_decoding`` (default the settings') goes into adnode_p2 / mlp_p2
    checkpoints."""
    from adnode_ros.training.prediction import prediction_errors

    unknown = [k for k in kinds if k not in KINDS]
    if unknown:
        raise ValueError(f"unknown model kind(s) {unknown}; choose from {', '.join(KINDS)}")
    spec = get_robot(robot)
    trajectories = read_trajectories(bags, robot, state_topic=state_topic, env_topic=env_topic,
                                     progress=progress)
    horizon = max(TrainSettings.for_profile(robot, k, profile).window_horizon() for k in kinds)
    try:
        train_tr, val_tr, split = split_for_training(
            trajectories, val_fraction, seed if split_seed is None else split_seed,
            spec.history_len, horizon)
    except ValueError as err:
        raise ValueError(f"{', '.join(str(b) for b in bags)}: {err}") from None
    train_w = make_windows(train_tr, spec.history_len, horizon)
    val_w = make_windows(val_tr, spec.history_len, horizon)
    # the latent regression of adnode_p2 / mlp_p2 needs no future: every history window
    history_w = (make_windows(train_tr, spec.history_len, 1),
                 make_windows(val_tr, spec.history_len, 1))
    digest = windows_digest(train_w)
    out = Path(out_dir)
    trained: dict[str, DynamicsModel] = {}
    records = []
    for kind in sorted(kinds, key=TRAIN_ORDER.index):
        settings = TrainSettings.for_profile(robot, kind, profile, device)
        if latent_decoding is not None:
            settings = replace(settings, latent_decoding=latent_decoding)
        phase1 = _phase1_for(kind, trained, out, robot, device)
        start = time.perf_counter()
        regression = kind in REGRESSION_KINDS
        model, history = train_model(kind, robot, train_w, val_w, settings, seed,
                                     progress=progress, phase1_model=phase1,
                                     regression_windows=history_w if regression else None)
        seconds = time.perf_counter() - start
        trained[kind] = model
        rmse = float(prediction_errors(model, val_w)["position"][-1])
        n_train, n_val = (len(w) for w in (history_w if regression else (train_w, val_w)))
        path = save_model(model, out / kind, data_digest=digest, training={
            "profile": profile, "seed": seed, "split_seed": seed if split_seed is None
            else split_seed, "bags": [str(b) for b in bags],
            "train_windows": n_train, "val_windows": n_val, "validation_split": split,
            "windows": "history (every step with M pairs before it)" if regression
            else f"prediction (M pairs + {horizon} future steps)",
            "epochs": _epochs(history), "seconds": round(seconds, 1),
            "settings": settings.to_dict(relevant_only=True),
            "val_rmse_position_last_step": rmse, "torch": torch.__version__})
        if history:  # fixed_node is adnode_p1's network relabelled: nothing trained
            plot_losses(history, path / "losses.png", title=f"{robot} {kind} ({profile})")
        records.append(TrainRecord(kind, path, seconds, n_train, n_val, _epochs(history),
                                   rmse))
    return records


def _phase1_for(kind: str, trained: dict[str, DynamicsModel], out: Path, robot: str,
                device: str) -> DynamicsModel | None:
    """The Phase 1 model ``kind`` builds on: trained in this call, else a checkpoint in
    ``out``, else None (train_model then trains one first)."""
    for base in PHASE1_OF.get(kind, ()):
        if base in trained:
            return trained[base]
    for base in PHASE1_OF.get(kind, ()):
        if (out / base / "config.json").exists():
            return load_model(out / base, robot=robot, device=device)
    return None


def set_threads(threads: int) -> None:
    """torch intra-op threads (the CLI's ``--threads``; 0 keeps torch's default)."""
    if threads > 0:
        torch.set_num_threads(threads)
