"""``adnode bench eval``: closed-loop evaluation throughput, ``--batch 1`` against the default
batch, beside the bound the compute floor and the simulator step allow.

Cells: Table 1's goal cell (``table1_goal_radial.yaml``, the seven kinds, ``--seeds`` seeds)
and one quadrotor cell (``table3_hover_sinusoidal.yaml``, AD-NODE Phase 2, ``--quad-seeds``
seeds). Per kind, the seeds run in blocks of B (the batch), each block first one episode after
the other (``--batch 1``: :meth:`EpisodeRunner.run`) and then batched
(:class:`~adnode_ros.eval.batch.BatchRunner`), so load from other processes hits both alike;
episodes per second = episodes ÷ the wall time of their runs.

The bound, per episode-step, measured in the same run on the same threads:

* **floor** (planned steps only): the planner's compute floor at the batched shape — for each
  Linear layer of the state net as specified (features, action and latent inputs; nothing
  folded) one float32 matmul over B·N columns (the faster operand orientation), summed over
  layers, × H × MPPI iterations, ÷ B (as ``bench planner``'s floor, at B·N samples);
* **sim**: one control step of the cell's simulator (median over ``--sim-steps`` steps with
  random actions within the bounds);
* **latent**: one ``model.latent`` call on B stacked inputs, ÷ B, counted where the latent
  core computes one (every step for e_k, once per episode for the held g(e₀), the planned
  steps for a history).

bound episodes/s = episodes ÷ Σ over the batched run's episodes of (steps × sim + planned
steps × floor + latent calls × latent). Everything else (noise, costs, the cores' bookkeeping, Python) is
overhead against it.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from adnode_ros.bench.common import machine_line, median, set_threads, table
from adnode_ros.dynamics import KINDS, DynamicsModel, load_model
from adnode_ros.eval.batch import BatchRunner, default_batch
from adnode_ros.eval.episode import EpisodeResult, EpisodeRunner
from adnode_ros.eval.scenario import Scenario, load_scenario, scenario_dir

#: cell -> scenario file.
CELLS = {"goal": "table1_goal_radial.yaml", "quadrotor": "table3_hover_sinusoidal.yaml"}
#: (bench/options.py lists the cells' names for the parser)
#: Targets of issue 19 (cell, measure, bound).
TARGETS = (("goal", "batched/bound", 0.8), ("quadrotor", "batched/bound", 0.8),
           ("goal", "batched/serial", 2.0))


@dataclass
class KindResult:
    """One kind's runs in one cell."""

    cell: str
    kind: str
    batch: int
    serial_s: float = 0.0
    batched_s: float = 0.0
    episodes: int = 0
    serial_steps: int = 0
    batched_steps: int = 0
    bound_s: float = 0.0   # Σ over the batched episodes of the bound's time
    floor_s: float = 0.0   # per planned episode-step
    sim_s: float = 0.0     # per episode-step
    latent_s: float = 0.0  # per episode-step
    agree: list[bool] = field(default_factory=list)


def _floor_per_step(model: DynamicsModel, settings, batch: int, reps: int) -> float:
    """H × iterations × Σ_layers min over orientations of one matmul over B·N columns, ÷ B."""
    n = batch * settings.num_samples
    total = 0.0
    for lin in (m for m in model.euler_transition()[0] if isinstance(m, torch.nn.Linear)):
        a, w = torch.randn(n, lin.in_features), torch.randn(lin.out_features, lin.in_features)
        wt, at = w.t().contiguous(), a.t().contiguous()
        out, out_t = torch.empty(n, lin.out_features), torch.empty(lin.out_features, n)
        best = []
        for fn in (lambda: torch.mm(a, wt, out=out), lambda: torch.mm(w, at, out=out_t)):
            fn()
            samples = []
            for _ in range(reps):
                t = time.perf_counter()
                fn()
                samples.append(time.perf_counter() - t)
            best.append(median(samples))
        total += min(best)
    return total * settings.horizon * settings.iterations / batch


def _sim_step(scenario: Scenario, steps: int, seed: int = 0) -> float:
    """Median time of one control step of the cell's simulator under random actions."""
    sim = scenario.simulator(seed)
    sim.reset(seed, scenario.start_state(seed))
    low, high = (np.asarray(b, dtype=float) for b in scenario.settings.bounds)
    rng = np.random.default_rng(seed)
    times = []
    for _ in range(steps):
        action = rng.uniform(low, high)
        t = time.perf_counter()
        sim.step(action)
        times.append(time.perf_counter() - t)
    return median(times)


def _latent_call(model: DynamicsModel, batch: int, reps: int) -> float:
    """One ``model.latent`` call on ``batch`` stacked inputs, ÷ batch."""
    spec = model.spec
    shape = {"history": (batch, model.history_len, spec.nx + spec.nu)}.get(
        model.latent_source, (batch, spec.ne))
    x = torch.randn(*shape)
    with torch.no_grad():
        model.latent_of(x)
        samples = []
        for _ in range(reps):
            t = time.perf_counter()
            model.latent_of(x)
            samples.append(time.perf_counter() - t)
    return median(samples) / batch


def run_kind(cell: str, scenario: Scenario, model: DynamicsModel, seeds: list[int],
             batch: int, sim_steps: int, reps: int, step_limit: int | None,
             num_samples: int | None) -> KindResult:
    """The serial and batched runs of one kind, block by block, and its bound."""
    from dataclasses import replace  # noqa: PLC0415

    settings = scenario.settings if num_samples is None else \
        replace(scenario.settings, num_samples=num_samples)
    r = KindResult(cell, model.kind, batch)
    serial = EpisodeRunner(scenario, model, settings, step_limit)
    batched = BatchRunner(scenario, model, batch, settings, step_limit)
    results: list[EpisodeResult] = []
    for i in range(0, len(seeds), batch):
        block = seeds[i:i + batch]
        t = time.perf_counter()
        one = [serial.run(s) for s in block]
        r.serial_s += time.perf_counter() - t
        t = time.perf_counter()
        many = {x.seed: x for x in batched.run(block)}
        r.batched_s += time.perf_counter() - t
        r.serial_steps += sum(x.steps for x in one)
        results += many.values()
        r.agree += [a.metrics.get("success") == many[a.seed].metrics.get("success") for a in one]
    r.episodes = len(results)
    r.batched_steps = sum(x.steps for x in results)
    r.floor_s = _floor_per_step(model, settings, batch, reps)
    r.sim_s = _sim_step(scenario, sim_steps)
    r.latent_s = _latent_call(model, batch, reps)
    warm = scenario.warmup_steps
    r.bound_s = sum(x.steps * r.sim_s + max(0, x.steps - warm) * r.floor_s
                    + _latent_calls(model, x.steps, warm) * r.latent_s for x in results)
    return r


def _latent_calls(model: DynamicsModel, steps: int, warm: int) -> int:
    """The latent computations of an episode of ``steps``: every step for e_k, once for the
    held g(e₀), once the history is complete for a history kind (zeros before)."""
    if model.latent_is_held:
        return 1
    return max(0, steps - warm) if model.uses_history else steps


def _f(x: float, digits: int = 2) -> str:
    return f"{x:.{digits}f}" if np.isfinite(x) else "—"


def report(results: list[KindResult], header: str) -> str:
    """Per kind and per cell: episodes/s serial, batched, bound; the ratios; the targets."""
    rows, cells = [], {}
    for r in results:
        rows.append([r.cell, r.kind, r.batch, r.episodes, _f(r.episodes / r.serial_s),
                     _f(r.episodes / r.batched_s), _f(r.serial_s / r.batched_s),
                     _f(r.episodes / r.bound_s), _f(r.bound_s / r.batched_s),
                     _f(1e3 * r.floor_s), _f(1e3 * r.sim_s), _f(1e3 * r.latent_s, 3),
                     f"{sum(r.agree)}/{len(r.agree)}"])
        c = cells.setdefault(r.cell, [0, 0.0, 0.0, 0.0])
        c[0] += r.episodes
        c[1] += r.serial_s
        c[2] += r.batched_s
        c[3] += r.bound_s
    cell_rows = [[name, n, _f(n / s), _f(n / b), _f(s / b), _f(n / bound), _f(bound / b)]
                 for name, (n, s, b, bound) in cells.items()]
    measures = {name: {"batched/bound": bound / b, "batched/serial": s / b}
                for name, (_, s, b, bound) in cells.items()}
    target_rows = []
    for cell, measure, low in TARGETS:
        if cell in measures:
            v = measures[cell][measure]
            target_rows.append([cell, f"{measure} >= {low}", _f(v),
                                "met" if v >= low else "MISSED"])
    return "\n".join([
        header, "",
        "Per kind (episodes/s; floor, sim, latent: ms per episode-step at the batch's shape):",
        "", table(["cell", "kind", "B", "episodes", "batch 1", "batch B", "B / 1", "bound",
                   "B / bound", "floor", "sim", "latent", "same success"], rows), "",
        "Per cell (all its kinds):", "",
        table(["cell", "episodes", "batch 1 eps/s", "batch B eps/s", "B / 1", "bound eps/s",
               "B / bound"], cell_rows), "",
        "Targets (issue 19):", "", table(["cell", "target", "measured", "verdict"],
                                         target_rows)])


def run(args: argparse.Namespace) -> int:
    """``adnode bench eval``."""
    set_threads(args.threads)
    if args.seeds < 1 or args.quad_seeds < 1:
        raise ValueError("--seeds and --quad-seeds must be >= 1")
    unknown = sorted(set(args.kinds or ()) - set(KINDS))
    if unknown:
        raise ValueError(f"unknown kinds {unknown}; choose from {', '.join(KINDS)}")
    results = []
    for cell in args.cells:
        scenario = load_scenario(scenario_dir() / CELLS[cell])
        kinds = (args.kinds or list(KINDS)) if cell == "goal" else args.quad_kinds
        seeds = list(range(args.seeds if cell == "goal" else args.quad_seeds))
        batch = args.batch or default_batch(scenario.robot)
        if cell == "quadrotor" and not args.batch:
            batch = args.quad_batch
        for kind in kinds:
            model = load_model(Path(args.models) / scenario.robot / kind, robot=scenario.robot)
            results.append(run_kind(cell, scenario, model, seeds, batch, args.sim_steps,
                                    args.reps, args.step_limit, args.samples))
            r = results[-1]
            print(f"  {cell} {kind}: {r.episodes} episodes, batch 1 {r.serial_s:.1f} s, "
                  f"batch {batch} {r.batched_s:.1f} s", flush=True)
    header = (f"adnode bench eval: {machine_line()}; cells {', '.join(args.cells)}; "
              f"{args.seeds} goal seeds, {args.quad_seeds} quadrotor seeds")
    print(report(results, header))
    return 0
