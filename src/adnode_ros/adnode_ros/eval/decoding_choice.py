"""``adnode eval decoding``: the evidence a latent decoding is chosen on, before any table runs.

For each history checkpoint (adnode_p2, mlp_p2 and their variants) and each decoding
(``raw``, ``nearest``): the 20-step position RMSE on the validation split of the training bag
(the split the checkpoint was trained with: ``training.split_seed``) and on the held-out
texture-switch windows (eval/switching.py), beside the Phase 1 model it was built on with the
true latent. Written as a markdown table.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from adnode_ros.data.dataset import read_trajectories, split_for_training
from adnode_ros.data.windows import make_windows
from adnode_ros.dynamics import derive_model, load_model, read_config
from adnode_ros.dynamics.config import DECODINGS
from adnode_ros.eval.switching import HORIZON, switching_windows
from adnode_ros.robots import get_robot
from adnode_ros.training.prediction import prediction_errors

PHASE1_REFERENCE = {"adnode_p2": "adnode_p1", "mlp_p2": "mlp_p1"}


def compare_decodings(checkpoints: Sequence[Path], bags: Sequence[str | Path],
                      val_fraction: float = 0.2, progress: bool = True) -> str:
    """The markdown table of the module docstring (diff-drive checkpoints)."""
    spec = get_robot("diffdrive")
    trajectories = read_trajectories(bags, "diffdrive", progress=progress)
    switching = switching_windows()
    val_by_seed = {}
    shown: set = set()
    lines = ["| checkpoint | decoding | validation 20-step position RMSE (m) | "
             "texture-switch 20-step position RMSE (m) | switch / Phase 1 |",
             "|---|---|---|---|---|"]
    for path in checkpoints:
        config = read_config(path)
        split_seed = int(config["training"].get("split_seed", config["training"].get("seed", 0)))
        if split_seed not in val_by_seed:
            _, val, _ = split_for_training(trajectories, val_fraction, split_seed,
                                           spec.history_len, HORIZON)   # as training splits
            val_by_seed[split_seed] = make_windows(val, spec.history_len, HORIZON)
        val = val_by_seed[split_seed]
        model = load_model(path, robot="diffdrive")
        reference = Path(path).parent / PHASE1_REFERENCE[model.kind]
        p1_switch = None
        if (reference / "config.json").exists():
            p1 = load_model(reference, robot="diffdrive")
            p1_switch = prediction_errors(p1, switching)["position"][-1]
            if (reference, split_seed) not in shown:
                shown.add((reference, split_seed))
                p1_val = prediction_errors(p1, val)["position"][-1]
                lines.append(f"| {reference} (true latent; split {split_seed}) | – | "
                             f"{p1_val:.4f} | {p1_switch:.4f} | 1.00 |")
        for decoding in DECODINGS:
            if decoding != "raw" and not model.config.latent_anchors:
                continue   # a checkpoint from before the latent support was stored
            variant = derive_model(model, model.kind, latent_decoding=decoding).eval()
            v = prediction_errors(variant, val)["position"][-1]
            s = prediction_errors(variant, switching)["position"][-1]
            ratio = f"{s / p1_switch:.2f}" if p1_switch else "–"
            lines.append(f"| {path} | {decoding} | {v:.4f} | {s:.4f} | {ratio} |")
    return "\n".join(lines) + "\n"
