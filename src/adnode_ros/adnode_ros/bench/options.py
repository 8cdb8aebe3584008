"""The options of ``adnode bench planner | graph | train | eval`` (kept free of heavy imports: the
parser is built for every ``adnode`` command)."""

from __future__ import annotations

import argparse
from collections.abc import Callable

PLANNER_CASES = ("goal", "path", "quadrotor")


def add_planner_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``adnode bench planner``."""
    p.add_argument("--cases", nargs="+", default=list(PLANNER_CASES), choices=PLANNER_CASES,
                   metavar="CASE", help=f"which cases ({', '.join(PLANNER_CASES)})")
    p.add_argument("--steps", type=int, default=200, help="timed control steps per case")
    p.add_argument("--warmup", type=int, default=10, help="untimed steps first")
    p.add_argument("--threads", type=int, default=None,
                   help="torch threads (default: torch's own choice)")
    p.add_argument("--device", default="cpu", help="cpu | cuda")
    p.add_argument("--samples", type=int, default=None, help="override N (e.g. smoke tests)")
    p.add_argument("--horizon", type=int, default=None, help="override H")
    p.add_argument("--models", default="models", help="folder of models/<robot>/<kind>")
    p.add_argument("--floor-reps", type=int, default=5,
                   help="matmul calls per floor sample (per layer and step)")
    p.add_argument("--block", type=int, default=10,
                   help="steps per block: ours, then pytorch_mppi on the same steps, then the "
                   "floor, block after block")
    p.add_argument("--no-pytorch-mppi", action="store_true", help="skip the comparison")
    p.add_argument("--profile", type=int, default=0, metavar="STEPS",
                   help="also print a torch.profiler summary of this many steps per case")
    p.add_argument("--seed", type=int, default=0)


def add_train_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``adnode bench train``."""
    p.add_argument("--robots", nargs="+", default=["diffdrive", "quadrotor"],
                   choices=["diffdrive", "quadrotor", "msd"], help="which robots")
    p.add_argument("--windows", type=int, default=8192,
                   help="training windows per epoch (the sample bag's, tiled)")
    p.add_argument("--bags", default="bags", help="folder holding <robot>_sample bags")
    p.add_argument("--max-horizon", type=int, default=None,
                   help="stop the curriculum at this horizon (smoke tests)")
    p.add_argument("--threads", type=int, default=None,
                   help="torch threads (default: torch's own choice)")
    p.add_argument("--device", default="cpu", help="cpu | cuda")
    p.add_argument("--seed", type=int, default=0)


def add_graph_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``adnode bench graph``."""
    p.add_argument("--profiles", nargs="+", default=["diffdrive", "sphero"],
                   choices=["diffdrive", "sphero"], help="which graph profiles")
    p.add_argument("--steps", type=int, default=1000, help="control steps per profile")
    p.add_argument("--rate", type=float, default=1.0, help="bag_player playback speed")
    p.add_argument("--work", default="out/bench/graph",
                   help="folder for the pre-rendered bags (kept and reused), logs and records")
    p.add_argument("--threads", type=int, default=1,
                   help="torch threads of latent_inference and mppi_planner (0: their files)")
    p.add_argument("--samples", type=int, default=None,
                   help="override the planner's N (smoke tests)")
    p.add_argument("--timeout", type=float, default=900.0,
                   help="give up on a profile after this many wall seconds")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--view", type=int, nargs="?", const=3, default=0, metavar="PAIRS",
                   help="run each profile in PAIRS (default 3) alternated pairs without and "
                   "with the live view (live_view, the planner's rollout markers, a connected "
                   "Foxglove protocol client); reports with / without of p50 and p99")
    p.add_argument("--split", action="store_true",
                   help="also run each profile as the graph split over two hosts (adnode "
                   "graph --part) on this one: latent_inference + mppi_planner over UDP on "
                   "loopback, no shared memory; reports split / single")
    p.add_argument("--separate", action="store_true",
                   help="also run each profile with one process per node (the graphs run the "
                   "pipeline in one node container); reports separate / composed")


EVAL_CELLS = ("goal", "quadrotor")


def add_eval_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``adnode bench eval``."""
    p.add_argument("--cells", nargs="+", default=list(EVAL_CELLS), choices=EVAL_CELLS,
                   help="Table 1's goal cell and a quadrotor hover cell")
    p.add_argument("--kinds", nargs="+", default=None,
                   help="the goal cell's kinds (default: all seven)")
    p.add_argument("--quad-kinds", nargs="+", default=["adnode_p2"],
                   help="the quadrotor cell's kinds")
    p.add_argument("--seeds", type=int, default=50, help="goal-cell seeds per kind")
    p.add_argument("--quad-seeds", type=int, default=4, help="quadrotor seeds per kind")
    p.add_argument("--batch", type=int, default=None,
                   help="the batch of every cell (default: the robot's, eval.batch."
                   "DEFAULT_BATCH; the quadrotor cell: --quad-batch)")
    p.add_argument("--quad-batch", type=int, default=4,
                   help="the quadrotor cell's batch when --batch is not given (its default "
                   "batch is 1, which has nothing to compare)")
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--sim-steps", type=int, default=200, help="simulator steps timed")
    p.add_argument("--reps", type=int, default=20,
                   help="timed calls per floor / latent sample")
    p.add_argument("--models", default="models", help="folder of models/<robot>/<kind>")
    p.add_argument("--step-limit", type=int, default=None, help="override (smoke tests)")
    p.add_argument("--samples", type=int, default=None, help="override N (smoke tests)")


#: (sub-command, help, options, module with run(args))
BENCHES: tuple[tuple[str, str, Callable[[argparse.ArgumentParser], None], str], ...] = (
    ("planner", "MPPI control step vs the compute floor and pytorch_mppi",
     add_planner_arguments, "adnode_ros.bench.planner"),
    ("graph", "frame -> /robot/planned_path latency through the node graph",
     add_graph_arguments, "adnode_ros.bench.graph"),
    ("train", "samples per second of Phase 1 training", add_train_arguments,
     "adnode_ros.bench.train"),
    ("eval", "closed-loop episodes per second: --batch 1 vs the default batch vs the bound",
     add_eval_arguments, "adnode_ros.bench.eval"),
)
