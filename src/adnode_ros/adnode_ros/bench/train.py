"""``adnode bench train``: samples per second of AD-NODE Phase 1 training.

One epoch at every horizon of the full profile's Phase 1 curriculum (1…H) of the real training
step (``phase1.rollout_loss`` through ``loop.run_epoch``: shuffled mini-batches of the full
profile's batch size, rollout through the model's differentiable ``step``, backward, Adam), on
windows cut from the shipped sample bag (``bags/<robot>_sample``) and tiled to ``--windows``
windows so every horizon sees full batches. A sample is one window (H predicted states).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from adnode_ros.bench.common import machine_line, set_threads, table
from adnode_ros.data.dataset import read_trajectories
from adnode_ros.data.windows import WindowSet, make_windows
from adnode_ros.dynamics import create_model
from adnode_ros.robots import get_robot
from adnode_ros.training.loop import WindowTensors, run_epoch
from adnode_ros.training.phase1 import rollout_loss
from adnode_ros.training.settings import TrainSettings


def tiled_windows(bag: Path, robot: str, horizon: int, count: int) -> WindowSet:
    """Windows of ``horizon`` future steps from ``bag``, repeated to ``count`` windows."""
    spec = get_robot(robot)
    windows = make_windows(read_trajectories([bag], robot, progress=False), spec.history_len,
                           horizon)
    reps = int(np.ceil(count / len(windows)))
    idx = np.tile(np.arange(len(windows)), reps)[:count]
    return windows.subset(idx)


def bench_robot(robot: str, bags: Path, windows: int, device: str, seed: int,
                max_horizon: int | None
                ) -> tuple[list[list[object]], tuple[float, float], int]:
    """Per-horizon rows, overall samples/s (wall, thread CPU) and the number of stages."""
    settings = TrainSettings.for_profile(robot, "adnode_p1", "full", device)
    p1 = settings.phase1
    curriculum = [h for h in p1.curriculum if max_horizon is None or h <= max_horizon]
    horizon = max(curriculum)
    data = tiled_windows(bags / f"{robot}_sample", robot, horizon, windows)
    torch.manual_seed(seed)
    model = create_model(robot, "adnode_p1", device=device)
    model.fit_normalization(data)
    tensors = WindowTensors.from_windows(data, device)
    optimizer = torch.optim.Adam(model.parameters(), lr=p1.lr_start)
    generator = torch.Generator().manual_seed(seed)
    loss_fn = lambda w: rollout_loss(model, w)  # noqa: E731
    rows, total_s, total_cpu, total_n = [], 0.0, 0.0, 0
    for h in curriculum:
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        start, cpu0 = time.perf_counter(), time.thread_time()
        run_epoch(loss_fn, tensors, p1.batch_size, optimizer, generator, [model], h)
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        seconds, cpu = time.perf_counter() - start, time.thread_time() - cpu0
        total_s += seconds
        total_cpu += cpu
        total_n += len(tensors)
        if h in (curriculum[0], curriculum[len(curriculum) // 2], curriculum[-1]):
            rows.append([robot, h, p1.batch_size, len(tensors), f"{seconds:.2f}",
                         f"{len(tensors) / seconds:,.0f}", f"{len(tensors) * h / seconds:,.0f}",
                         f"{len(tensors) / cpu:,.0f}"])
    return rows, (total_n / total_s, total_n / total_cpu), len(curriculum)


def run(args: argparse.Namespace) -> int:
    """``adnode bench train``."""
    set_threads(args.threads)
    if args.windows < 1:
        raise ValueError("--windows must be >= 1")
    rows, summary = [], []
    for robot in args.robots:
        r, (rate, rate_cpu), stages = bench_robot(robot, Path(args.bags), args.windows,
                                                  args.device, args.seed, args.max_horizon)
        rows += r
        summary.append([robot, stages, f"{rate:,.0f}", f"{rate_cpu:,.0f}"])
    print(f"adnode bench train: {machine_line(args.device)}; device {args.device}")
    print("\nPhase 1 (adnode_p1, full-profile batch size), one epoch per curriculum stage:\n")
    print(table(["robot", "horizon", "batch", "windows", "epoch s", "samples/s",
                 "predicted states/s", "samples/CPU-s"], rows))
    print("\nOver the whole curriculum (one epoch per stage):\n")
    print(table(["robot", "stages", "samples/s", "samples/CPU-s"], summary))
    print("\n(samples/CPU-s: per second of this thread's CPU time; with more than one torch "
          "thread it overstates)")
    return 0
