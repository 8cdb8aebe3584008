"""``adnode bench planner``: the MPPI control step against the compute floor and pytorch_mppi.

For each case (diff-drive goal N 500 H 20, diff-drive path N 800 H 15, quadrotor N 4096 H 40)
with the shipped AD-NODE P2 model, one control step is: the adaptive module call
z = h(last M pairs), then ``MPPI.plan`` (noise, rollout, cost, weights, update, the mean's
trajectory), then the action read back to the host. The state is advanced by the model itself
with the planned action (untimed), so every step plans from a new state and history.

In the same run, in alternating blocks of ``--block`` steps (ours drives a block, pytorch_mppi
plans from the same steps, the floor is sampled once per step), so that load from other
processes hits all three alike while each keeps its working set in the caches:

* **floor**: for each Linear layer of the state net as specified (the latent and action inputs
  included, nothing folded), 2·in·out multiply-adds over all N·H evaluations divided by the
  machine's float32 matmul throughput on that layer's own shape [N, in] × [in, out], measured
  now on the same threads (the faster of the two operand orientations ``torch.mm`` offers),
  summed over layers. Equivalently H × Σ_layers (time of one such matmul).
* **pytorch_mppi** 0.9.1 (if installed: ``pip install pytorch-mppi==0.9.1``), wired as a user
  would: ``dynamics`` = the model's plain batched ``step`` (the reference of the equivalence
  test) with z held, ``running_cost`` = the same critic evaluated per step, the same N, H, λ, σ
  and bounds, under ``torch.no_grad``, z from the same adaptive-module call.

Times are wall clock (what a control loop sees) and thread CPU time (what the step costs when
other processes share the cores); medians and p99 over ``steps`` steps after a warm-up.
"""

from __future__ import annotations

import argparse
import copy
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from adnode_ros.bench.common import Timer, machine_line, median, p99, set_threads, table
from adnode_ros.control.mppi import MPPI, DynamicsMotionModel, MPPISettings
from adnode_ros.control.tasks import make_critic
from adnode_ros.dynamics.base import DynamicsModel
from adnode_ros.dynamics.checkpoint import load_model

#: case -> (robot, MPPI preset); the preset sets N and H (500/20, 800/15, 4096/40).
CASES = {"goal": ("diffdrive", "diffdrive_goal"), "path": ("diffdrive", "diffdrive_path"),
         "quadrotor": ("quadrotor", "quadrotor")}
#: Targets of issue 8 on the reference 2-core CPU: (case, measure, bound).
TARGETS = (("goal", "ours/floor", "<=", 2.0), ("goal", "pytorch_mppi/ours", ">=", 2.0),
           ("quadrotor", "ours/floor", "<=", 1.5))
PYTORCH_MPPI_VERSION = "0.9.1"
START_STATES = {"diffdrive": [1.0, 0.3, 2.8, 0.0, 0.0, 0.0],
                "quadrotor": [0.2, -0.2, 0.2, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]}


@dataclass
class CaseResult:
    """Per-step samples (s) of one case."""

    name: str
    num_samples: int
    horizon: int
    ours_wall: list[float] = field(default_factory=list)
    ours_cpu: list[float] = field(default_factory=list)
    theirs_wall: list[float] = field(default_factory=list)
    theirs_cpu: list[float] = field(default_factory=list)
    layer_s: list[list[float]] = field(default_factory=list)  # per layer: one matmul call, s
    layer_cpu: list[list[float]] = field(default_factory=list)  # the same in thread CPU time
    layers: list[tuple[int, int]] = field(default_factory=list)  # (in, out)
    fused: bool = False

    def floor_s(self, cpu: bool = False) -> float:
        """H × Σ_layers median(one matmul), s (wall or thread CPU time)."""
        return self.horizon * sum(median(t) for t in (self.layer_cpu if cpu else self.layer_s))


def pytorch_mppi_module():
    """The installed ``pytorch_mppi`` module and its version, or (None, reason)."""
    try:
        from importlib.metadata import version  # noqa: PLC0415

        import pytorch_mppi  # noqa: PLC0415
    except ImportError:
        return None, ("pytorch_mppi is NOT installed: its column is empty. Install the "
                      f"benchmark extra: pip install pytorch-mppi=={PYTORCH_MPPI_VERSION}")
    found = version("pytorch-mppi")
    if found != PYTORCH_MPPI_VERSION:
        return pytorch_mppi, (f"pytorch_mppi {found} installed; the issue's comparison is "
                              f"against {PYTORCH_MPPI_VERSION}")
    return pytorch_mppi, f"pytorch_mppi {found}"


#: Benchmark case -> the task whose cost it plans: J1 to the origin, J2 on the stadium, J3 on
#: the circle.
CASE_TASKS = {"goal": "goal", "path": "stadium", "quadrotor": "circle"}


def case_critic(settings: MPPISettings, case: str):
    """The case's cost (:data:`CASE_TASKS`)."""
    return make_critic(settings, CASE_TASKS[case])


class StepCost:
    """A critic as pytorch_mppi's ``running_cost(state [K, nx], action [K, nu], t)``: the
    critic's term k = t + 1 (its references sliced to that row); the k = 0 term is the same
    for every sample and pytorch_mppi has none."""

    REFERENCES = ("ref_xy", "ref_heading", "ref_pos", "ref_vel")

    def __init__(self, critic, horizon: int) -> None:
        self.per_step = []
        for t in range(horizon):
            c = copy.copy(critic)
            for name in self.REFERENCES:
                if hasattr(critic, name):  # views: prepare() refills the critic's tensors
                    setattr(c, name, getattr(critic, name)[t + 1:t + 2])
            self.per_step.append(c)

    def __call__(self, state: torch.Tensor, action: torch.Tensor, t: int) -> torch.Tensor:
        return self.per_step[t](state[:, None], action[:, None])


class Case:
    """One planner case: model, our MPPI, optionally pytorch_mppi, floor operands."""

    def __init__(self, name: str, models: Path, device: str, num_samples: int | None,
                 horizon: int | None, torch_mppi, seed: int = 0) -> None:
        robot, preset = CASES[name]
        overrides = {"device": device, "seed": seed}
        if num_samples:
            overrides["num_samples"] = num_samples
        if horizon:
            overrides["horizon"] = horizon
        self.name = name
        self.settings = MPPISettings.preset(preset, **overrides)
        dev = self.settings.torch_device
        self.device = dev
        self.model: DynamicsModel = load_model(models / robot / "adnode_p2", robot, dev)
        self.spec = self.model.spec
        self.critic = case_critic(self.settings, name)
        self.motion = DynamicsMotionModel(self.model)
        self.planner = MPPI(self.settings, self.motion, self.critic)
        #: the last M (state, action) pairs, oldest first
        self.history: deque[np.ndarray] = deque(maxlen=self.model.history_len)
        self.state = np.asarray(START_STATES[robot], dtype=float)
        self.time = 0.0
        self.z = torch.zeros(1, self.model.nz, device=dev)
        for _ in range(self.model.history_len):
            self.history.append(np.concatenate([self.state, self.spec.safe_action]))
        n, h = self.settings.num_samples, self.settings.horizon
        self.linears = [m for m in self.model.euler_transition()[0]
                        if isinstance(m, torch.nn.Linear)]
        g = torch.Generator(device=dev).manual_seed(seed)
        self.operands = []
        for lin in self.linears:
            a = torch.randn(n, lin.in_features, device=dev, generator=g)
            w = torch.randn(lin.out_features, lin.in_features, device=dev, generator=g)
            self.operands.append((a, w.t().contiguous(), w, torch.empty(n, lin.out_features,
                                                                        device=dev),
                                  a.t().contiguous(),
                                  torch.empty(lin.out_features, n, device=dev)))
        self.result = CaseResult(name, n, h, layers=[(m.in_features, m.out_features)
                                                     for m in self.linears],
                                 fused=self.motion.fused is not None)
        self.result.layer_s = [[] for _ in self.linears]
        self.result.layer_cpu = [[] for _ in self.linears]
        self.theirs = self._pytorch_mppi(torch_mppi) if torch_mppi is not None else None

    def _pytorch_mppi(self, module):
        s, spec = self.settings, self.spec
        sigma = torch.tensor(s.noise_sigma, device=self.device)
        low, high = (torch.tensor(b, device=self.device) for b in s.bounds)
        z_of = lambda: self.z  # noqa: E731  (the latent of the current step)

        def dynamics(x: torch.Tensor, u: torch.Tensor, t: int) -> torch.Tensor:
            z = z_of()
            return self.model.step(x, u, z.expand(x.shape[0], -1))

        nominal = torch.tensor(spec.safe_action, device=self.device)
        return module.MPPI(dynamics, StepCost(self.critic, s.horizon), spec.nx,
                           torch.diag(sigma ** 2), num_samples=s.num_samples, horizon=s.horizon,
                           device=self.device, lambda_=s.lambda_, u_min=low, u_max=high,
                           u_init=nominal, U_init=nominal.expand(s.horizon, -1).clone(),
                           step_dependent_dynamics=True)

    # -- the timed calls -----------------------------------------------------------------
    def _latent(self, history: np.ndarray) -> torch.Tensor:
        with torch.no_grad():
            return self.model.latent(
                history=torch.as_tensor(history, dtype=torch.float32, device=self.device)[None])

    def snapshot(self) -> tuple[np.ndarray, float, np.ndarray]:
        """(state, time, history pairs [M, nx+nu]) of the current step."""
        return self.state.copy(), self.time, np.stack(self.history)

    def ours(self, step: tuple[np.ndarray, float, np.ndarray]) -> np.ndarray:
        """One control step of our planner (the adaptive module, then MPPI); the action on
        the host."""
        state, t, history = step
        self.z = self._latent(history)
        result = self.planner.plan(state, self.z, t)
        return result.action.cpu().numpy()

    def pytorch_mppi(self, step: tuple[np.ndarray, float, np.ndarray]) -> np.ndarray:
        """The same control step with pytorch_mppi (the adaptive module, the critic's
        references prepared as ours are, then ``command``)."""
        state, t, history = step
        self.z = self._latent(history)
        x0 = torch.as_tensor(state, dtype=torch.float32, device=self.device)
        self.critic.prepare(x0, t)
        with torch.no_grad():
            return self.theirs.command(x0).cpu().numpy()

    def floor_sample(self, timer: Timer, reps: int) -> None:
        """One sample of each layer's matmul time (best orientation), s per call."""
        for i, (a, wt, w, out, a_t, out_t) in enumerate(self.operands):
            row = timer(lambda a=a, wt=wt, out=out: [torch.mm(a, wt, out=out)
                                                   for _ in range(reps)])
            col = timer(lambda w=w, a_t=a_t, out_t=out_t: [torch.mm(w, a_t, out=out_t)
                                                         for _ in range(reps)])
            self.result.layer_s[i].append(min(row[0], col[0]) / reps)
            self.result.layer_cpu[i].append(min(row[1], col[1]) / reps)

    def advance(self, action: np.ndarray) -> None:
        """Move the (model-simulated) robot one step with ``action``."""
        with torch.no_grad():
            x = torch.as_tensor(self.state, dtype=torch.float32, device=self.device)[None]
            u = torch.as_tensor(action, dtype=torch.float32, device=self.device)[None]
            nxt = self.model.step(x, u, self.z).cpu().double().numpy()[0]
        if not np.all(np.isfinite(nxt)):
            nxt = np.asarray(START_STATES[self.model.robot], dtype=float)
        self.history.append(np.concatenate([self.state, action]))
        self.state = nxt
        self.time += self.spec.dt


def run_case(case: Case, steps: int, warmup: int, timer: Timer, floor_reps: int,
             block: int) -> CaseResult:
    """``warmup`` + ``steps`` control steps in blocks of ``block``: our planner drives the
    (model-simulated) robot through a block, then pytorch_mppi plans from the same steps
    (states, times, histories), then the floor is sampled once per step. Blocks keep each
    one's working set in the caches as in a control loop that runs one planner, and
    interleaving them lets load from other processes hit all three alike."""
    r = case.result
    total = warmup + steps
    for start in range(0, total, block):
        ks = range(start, min(start + block, total))
        visited = []
        for k in ks:
            step = case.snapshot()
            visited.append((k, step))
            holder: list[np.ndarray] = []
            wall, cpu = timer(lambda step=step, holder=holder: holder.append(case.ours(step)))
            if k >= warmup:
                r.ours_wall.append(wall)
                r.ours_cpu.append(cpu)
            case.advance(holder[0])
        if case.theirs is not None:
            for k, step in visited:
                wall, cpu = timer(lambda step=step: case.pytorch_mppi(step))
                if k >= warmup:
                    r.theirs_wall.append(wall)
                    r.theirs_cpu.append(cpu)
        for k, _ in visited:
            if k >= warmup:
                case.floor_sample(timer, floor_reps)
    return r


def _ms(x: float) -> str:
    return "—" if not np.isfinite(x) else f"{1e3 * x:.2f}"


def _ratio(a: float, b: float) -> str:
    return "—" if not (np.isfinite(a) and np.isfinite(b) and b > 0) else f"{a / b:.2f}"


def report(results: list[CaseResult], note: str, header: str) -> str:
    """The tables: per-step times and ratios, the per-layer floor, the targets."""
    rows = []
    for r in results:
        floor = r.floor_s()
        rows.append([r.name, r.num_samples, r.horizon, _ms(floor), _ms(median(r.ours_wall)),
                     _ms(p99(r.ours_wall)), _ratio(median(r.ours_wall), floor),
                     _ms(median(r.theirs_wall)), _ms(p99(r.theirs_wall)),
                     _ratio(median(r.theirs_wall), median(r.ours_wall))])
    cpu_rows = [[r.name, _ms(r.floor_s(cpu=True)), _ms(median(r.ours_cpu)),
                 _ms(p99(r.ours_cpu)), _ratio(median(r.ours_cpu), r.floor_s(cpu=True)),
                 _ms(median(r.theirs_cpu)), _ratio(median(r.theirs_cpu), median(r.ours_cpu))]
                for r in results]
    out = [header, note, "",
           "Per control step, wall clock (ms):", "",
           table(["case", "N", "H", "floor", "ours med", "ours p99", "ours/floor",
                  "pytorch_mppi med", "pytorch_mppi p99", "pytorch_mppi/ours"], rows), "",
           "Per control step, thread CPU time (ms; what the step costs when other processes "
           "share the cores):", "",
           table(["case", "floor", "ours med", "ours p99", "ours/floor", "pytorch_mppi med",
                  "pytorch_mppi/ours"], cpu_rows), "",
           "Floor per layer (one [N, in] × [in, out] float32 matmul, median wall; × H per "
           "step):", ""]
    layer_rows = []
    for r in results:
        for (i, o), ts in zip(r.layers, r.layer_s, strict=True):
            t = median(ts)
            gflop = 2.0 * r.num_samples * i * o
            layer_rows.append([r.name, f"[{r.num_samples}, {i}] × [{i}, {o}]",
                               f"{1e-9 * gflop * r.horizon:.4f}",
                               f"{1e-9 * gflop / t:.1f}" if t > 0 else "—",
                               _ms(t * r.horizon)])
    out += [table(["case", "shape", "GFLOP per step", "GFLOP/s", "ms per step"], layer_rows),
            ""]
    by_name = {r.name: r for r in results}
    target_rows = []
    for name, measure, op, bound in TARGETS:
        r = by_name.get(name)
        if r is None:
            continue
        values = []
        for cpu in (False, True):
            ours = median(r.ours_cpu if cpu else r.ours_wall)
            if measure == "ours/floor":
                values.append(ours / r.floor_s(cpu))
            else:
                theirs = r.theirs_cpu if cpu else r.theirs_wall
                values.append(median(theirs) / ours if theirs else np.nan)
        verdicts = []
        for v in values:
            met = (v <= bound if op == "<=" else v >= bound) if np.isfinite(v) else None
            verdicts.append({True: "met", False: "MISSED", None: "not measured"}[met])
        target_rows.append([name, f"{measure} {op} {bound}",
                            *("—" if not np.isfinite(v) else f"{v:.2f}" for v in values),
                            *verdicts])
    out += ["Targets (issue 8):", "",
            table(["case", "target", "wall", "cpu", "wall verdict", "cpu verdict"],
                  target_rows)]
    if any(not r.fused for r in results):
        out.append("note: a case without the fused rollout ran the per-step reference")
    return "\n".join(out)


def profile_case(case: Case, steps: int) -> str:
    """torch.profiler summary of ``steps`` of our control steps (self CPU time, top ops)."""
    from torch.profiler import ProfilerActivity, profile  # noqa: PLC0415

    activities = [ProfilerActivity.CPU]
    if case.device.type == "cuda":
        activities.append(ProfilerActivity.CUDA)
    with profile(activities=activities, record_shapes=True) as prof:
        for _ in range(steps):
            case.advance(case.ours(case.snapshot()))
    return prof.key_averages(group_by_input_shape=True).table(
        sort_by="self_cpu_time_total", row_limit=20, max_name_column_width=28,
        max_shapes_column_width=60)


def run(args: argparse.Namespace) -> int:
    """``adnode bench planner``."""
    set_threads(args.threads)
    if args.steps < 1 or args.warmup < 0 or args.block < 1:
        raise ValueError("--steps and --block must be >= 1 and --warmup >= 0")
    module, note = (None, "pytorch_mppi skipped (--no-pytorch-mppi)")
    if not args.no_pytorch_mppi:
        module, note = pytorch_mppi_module()
    timer = Timer(args.device)
    results = []
    cases = []
    for name in args.cases:
        if name not in CASES:
            raise ValueError(f"unknown case {name!r}; choose from {', '.join(CASES)}")
        case = Case(name, Path(args.models), args.device, args.samples, args.horizon, module,
                    args.seed)
        cases.append(case)
        results.append(run_case(case, args.steps, args.warmup, timer, args.floor_reps,
                                args.block))
        print(f"  {name}: {args.steps} steps done", flush=True)
    header = (f"adnode bench planner: {machine_line(args.device)}; device "
              f"{cases[0].device if cases else args.device}; {args.steps} steps after "
              f"{args.warmup} warm-up, blocks of {args.block}")
    print(report(results, note, header))
    if args.profile:
        for case in cases:
            print(f"\ntorch.profiler, {case.name}, {args.profile} control steps "
                  "(ours; self CPU time):")
            print(profile_case(case, args.profile))
    return 0
