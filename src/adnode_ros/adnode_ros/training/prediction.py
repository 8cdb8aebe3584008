"""Multi-step prediction error of learned dynamics (the paper's prediction-error figure).

For every window the latent (``model.latent``, decoded as the checkpoint says) is held over
the whole horizon, chosen by the model's ``latent_source``: ``env`` → g(e at the window
start), ``env0`` → g(e at the trajectory's first step) (the fixed NODE), ``history`` → h(the M
pairs before the window). Errors are RMSE over
windows at each prediction step 1..H: position (m), velocity (m/s) and heading (rad; wrapped
difference for the diff-drive, the angle between the (cos θ, sin θ) vectors for the
Sphero, 2·arccos|q_e^w| with q_e = q_gt ⊗ q̂⁻¹ for the quadrotor).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from adnode_ros.data.messages import GROUND_TRUTH_TOPIC
from adnode_ros.data.windows import WindowSet
from adnode_ros.dynamics import DynamicsModel
from adnode_ros.robots import RobotSpec, get_robot
from adnode_ros.robots.frames import wrap_angle

#: Which state components are position / velocity / heading, per robot.
ERROR_GROUPS = {
    "diffdrive": {"position": [0, 1], "velocity": [3, 4], "heading": [2]},
    "quadrotor": {"position": [0, 1, 2], "velocity": [3, 4, 5], "orientation": [6, 7, 8, 9]},
    "msd": {"position": [0], "velocity": [1]},
    "sphero": {"position": [0, 1], "velocity": [4, 5], "heading": [2, 3]},
}


def latent_for_windows(model: DynamicsModel, windows: WindowSet) -> torch.Tensor:
    """The held latent z [B, nz] of every window (see module docstring)."""
    dev = model.device
    return model.latent(history=torch.as_tensor(windows.history, device=dev),
                        env=torch.as_tensor(windows.env[:, 0], device=dev),
                        env0=torch.as_tensor(windows.env0, device=dev))


@torch.no_grad()
def predict_windows(model: DynamicsModel, windows: WindowSet, horizon: int | None = None,
                    batch: int = 4096) -> np.ndarray:
    """Predicted states [B, H, nx] of every window with the latent held (eval mode)."""
    model.eval()
    h = horizon or windows.actions.shape[1]
    out = []
    for i in range(0, len(windows), batch):
        w = windows.subset(np.arange(i, min(i + batch, len(windows))))
        z = latent_for_windows(model, w)
        x0 = torch.as_tensor(w.state, device=model.device)
        u = torch.as_tensor(w.actions[:, :h], device=model.device)
        out.append(model.rollout(x0, u, z).cpu().numpy())
    return np.concatenate(out)


def quaternion_angle(q_gt: np.ndarray, q_hat: np.ndarray) -> np.ndarray:
    """Rotation angle (rad) between unit quaternions [..., 4] ([w, x, y, z]):
    2·arccos|w of q_gt ⊗ q̂⁻¹| = 2·arccos|q_gt · q̂|."""
    q_hat = q_hat / np.linalg.norm(q_hat, axis=-1, keepdims=True)
    dot = np.abs(np.sum(q_gt * q_hat, axis=-1))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


def step_errors(spec: RobotSpec, predicted: np.ndarray, truth: np.ndarray) -> dict[str, np.ndarray]:
    """RMSE per prediction step [H] for each error group of the robot."""
    errors = {}
    for name, idx in ERROR_GROUPS[spec.name].items():
        if name == "orientation":
            sq = quaternion_angle(truth[..., idx], predicted[..., idx]) ** 2
        elif name == "heading" and len(idx) == 2:  # (cos θ, sin θ): the angle between them
            c, s = idx
            sq = np.arctan2(predicted[..., s] * truth[..., c] - predicted[..., c] * truth[..., s],
                            predicted[..., c] * truth[..., c] + predicted[..., s] * truth[..., s]
                            ) ** 2
        elif name == "heading":
            sq = wrap_angle(predicted[..., idx[0]] - truth[..., idx[0]]) ** 2
        else:
            sq = np.sum((predicted[..., idx] - truth[..., idx]) ** 2, axis=-1)
        errors[name] = np.sqrt(np.mean(sq, axis=0))
    return errors


def prediction_errors(model: DynamicsModel, windows: WindowSet,
                      horizon: int | None = None) -> dict[str, np.ndarray]:
    """RMSE per prediction step for each group (position, velocity, heading/orientation)."""
    h = horizon or windows.future.shape[1]
    pred = predict_windows(model, windows, h)
    return step_errors(model.spec, pred, windows.future[:, :h])


def plot_prediction_errors(errors: dict[str, dict[str, np.ndarray]], png: str | Path,
                           title: str = "") -> None:
    """One panel per error group, one line per model kind ({kind: {group: [H]}})."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    groups = list(next(iter(errors.values())))
    fig = Figure(figsize=(4.2 * len(groups), 3.6))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(groups), squeeze=False)[0]
    units = {"position": "m", "velocity": "m/s", "heading": "rad", "orientation": "rad"}
    for ax, group in zip(axes, groups):
        for kind, errs in errors.items():
            steps = np.arange(1, len(errs[group]) + 1)
            style = "-" if kind.startswith("adnode") else "--"
            ax.plot(steps, errs[group], style, label=kind, marker=".", markersize=3)
        ax.set_xlabel("prediction step")
        ax.set_ylabel(f"{group} RMSE ({units[group]})")
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    Path(png).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=120)


def evaluate_models(robot: str, model_dirs: list[Path], test_bags: list[str | Path],
                    out_dir: str | Path, horizon: int = 20, progress: bool = True,
                    state_topic: str = GROUND_TRUTH_TOPIC
                    ) -> dict[str, dict[str, np.ndarray]]:
    """Prediction errors of every checkpoint in ``model_dirs`` on the test bags, states read
    from ``state_topic`` (``/robot/odom`` for the camera pipeline's estimates); writes
    ``prediction_errors.md`` (RMSE at steps 1, 5, 10, 20) and ``prediction_errors.png``."""
    from adnode_ros.data.dataset import read_trajectories
    from adnode_ros.data.windows import make_windows
    from adnode_ros.dynamics import load_model

    spec = get_robot(robot)
    windows = make_windows(read_trajectories(test_bags, robot, state_topic=state_topic,
                                             progress=progress),
                           spec.history_len, horizon)
    errors = {}
    for d in model_dirs:
        model = load_model(d, robot=robot)
        errors[Path(d).name] = prediction_errors(model, windows, horizon)  # variants too
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "prediction_errors.md").write_text(
        errors_table(errors, f"{robot}: {len(windows)} test windows (states from "
                     f"{state_topic}) from {', '.join(str(b) for b in test_bags)}"))
    plot_prediction_errors(errors, out / "prediction_errors.png",
                           title=f"{robot} prediction error on the test set")
    return errors


def errors_table(errors: dict[str, dict[str, np.ndarray]], caption: str,
                 steps: tuple[int, ...] = (1, 5, 10, 20)) -> str:
    """Markdown table: one row per kind, columns group@step (RMSE)."""
    groups = list(next(iter(errors.values())))
    h = len(next(iter(next(iter(errors.values())).values())))
    steps = tuple(s for s in steps if s <= h)
    head = ["model"] + [f"{g} @{s}" for g in groups for s in steps]
    lines = [caption, "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for kind, errs in errors.items():
        cells = [f"{errs[g][s - 1]:.4f}" for g in groups for s in steps]
        lines.append(f"| {kind} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
