"""Choose the Sphero MPPI presets on the in-process Table 4 loop (eval/sphero_loop.py), once for
both models: for each candidate (temperature λ, noise σ) of a task, run AD-NODE (Phase 2) and
the fixed NODE on held-out seeds (past Table 4's 0–9) in both layouts and print the median
effective sample size of the planned steps, the mean score (mm, Table 4's rule) per model and
their mean; the table's presets are the candidates with the lowest mean over both models
among those whose median effective sample size is at least ``--min-ess``.

    python scripts/sphero_presets.py --task goal --lambdas 0.01 0.1 0.3 1 --seeds 10 11 12
"""

from __future__ import annotations

import argparse
import itertools
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from adnode_ros.control.mppi import MPPISettings
from adnode_ros.dynamics import load_model
from adnode_ros.eval import table4
from adnode_ros.eval.sphero_loop import SpheroEpisodeRunner

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", choices=table4.TASKS, required=True)
    parser.add_argument("--lambdas", type=float, nargs="+", required=True)
    parser.add_argument("--sigmas", type=float, nargs=2, action="append",
                        help="noise σ (u_forward, u_turn); repeat for several (default: the "
                        "preset's)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[10, 11, 12])
    parser.add_argument("--models", default=str(REPO / "models" / "sphero"))
    parser.add_argument("--min-ess", type=float, default=10.0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    base = MPPISettings.preset(table4.PRESETS[args.task])
    sigmas = [tuple(s) for s in args.sigmas] if args.sigmas else [base.noise_sigma]
    models = {k: load_model(Path(args.models) / k, robot="sphero") for k in table4.MODELS}
    print(f"task {args.task}, seeds {args.seeds}, layouts {table4.LAYOUTS}; preset {base}")
    rows = []
    for lam, sigma in itertools.product(args.lambdas, sigmas):
        settings = replace(base, lambda_=lam, noise_sigma=sigma)
        scores: dict[str, list[float]] = {k: [] for k in models}
        ess: list[float] = []
        started = time.perf_counter()
        for kind, model in models.items():
            for layout in table4.LAYOUTS:
                runner = SpheroEpisodeRunner(args.task, layout, model, settings)
                for seed in args.seeds:
                    ep = runner.episode(seed)
                    scores[kind].append(ep.score_mm)
                    ess += ep.effective_samples.tolist()
        means = {k: float(np.mean(v)) for k, v in scores.items()}
        row = (lam, sigma, float(np.median(ess)), means, float(np.mean(list(means.values()))))
        rows.append(row)
        print(f"λ {lam:g} σ {sigma}: median ESS {row[2]:.1f}; mean mm "
              + ", ".join(f"{k} {v:.1f}" for k, v in means.items())
              + f"; both {row[4]:.1f} ({time.perf_counter() - started:.0f} s)", flush=True)
    ok = [r for r in rows if r[2] >= args.min_ess]
    if ok:
        best = min(ok, key=lambda r: r[4])
        print(f"chosen: λ {best[0]:g}, σ {best[1]} (median ESS {best[2]:.1f}, mean {best[4]:.1f}"
              " mm over both models)")
    else:
        print(f"no candidate reaches a median ESS of {args.min_ess}")


if __name__ == "__main__":
    main()
