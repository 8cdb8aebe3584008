"""``adnode eval``: prediction error, latent decoding, closed-loop scenarios, the paper's tables
(Table 4 through the ROS graph), the report and the batch check."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from adnode_ros.eval.table_summary import TableReport
    from adnode_ros.eval.tables import RunOptions



def _cmd_eval_decoding(args: argparse.Namespace) -> int:
    from adnode_ros.eval.decoding_choice import compare_decodings
    from adnode_ros.training.workflow import set_threads

    set_threads(args.threads)
    text = compare_decodings([Path(c) for c in args.checkpoints], args.data)
    print(text, end="")
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text)
    return 0


def _cmd_eval_model(args: argparse.Namespace) -> int:
    from adnode_ros.training.prediction import errors_table, evaluate_models
    from adnode_ros.training.workflow import set_threads

    set_threads(args.threads)
    root = Path(args.models or f"models/{args.robot}")
    dirs = [root / k for k in args.model] if args.model else \
        sorted(p.parent for p in root.glob("*/config.json"))
    if not dirs:
        raise ValueError(f"no checkpoints under {root}")
    out = Path(args.out or f"results/prediction/{args.robot}")
    errors = evaluate_models(args.robot, dirs, args.data, out, horizon=args.horizon,
                             state_topic=args.state_topic)
    print(errors_table(errors, f"{args.robot} prediction RMSE"))
    print(f"wrote {out / 'prediction_errors.md'} and {out / 'prediction_errors.png'}")
    return 0


def _eval_options(args: argparse.Namespace) -> RunOptions:
    from adnode_ros.eval.tables import RunOptions
    from adnode_ros.training.workflow import set_threads

    set_threads(args.threads)
    return RunOptions(runs=args.runs, resume=args.resume, quick=args.quick,
                      summary_only=getattr(args, "summary_only", False),
                      batch=getattr(args, "batch", None), ray=getattr(args, "ray", None),
                      block=getattr(args, "block", 1))


def _print_report(report: TableReport) -> int:
    print(report.markdown)
    print(f"wrote {report.path} and {len(report.plots)} plot(s) under "
          f"{report.plots[0].parent if report.plots else report.path.parent}")
    return 0


def _cmd_eval_run(args: argparse.Namespace) -> int:
    from adnode_ros.eval.tables import run_scenario_file

    options = _eval_options(args)
    return _print_report(run_scenario_file(args.scenario, args.model, args.models, args.out,
                                           options, command=" ".join(["adnode", *sys.argv[1:]])))


def _cmd_eval_report(args: argparse.Namespace) -> int:
    from adnode_ros.eval.report import write_report

    path = write_report(args.out, args.results, args.models)
    print(path.read_text())
    print(f"wrote {path}")
    return 0


def _cmd_eval_batch_check(args: argparse.Namespace) -> int:
    from adnode_ros.eval.batch_check import check_table, report

    text = report(args.table, check_table(args.table, Path(args.results) / "raw", args.models,
                                          args.batch))
    print(text)
    if args.out:
        Path(args.out).write_text(text)
        print(f"wrote {args.out}")
    return 0


def _cmd_eval_table(args: argparse.Namespace) -> int:
    from adnode_ros.eval.tables import run_table

    options = _eval_options(args)
    return _print_report(run_table(args.eval_command, args.models, args.out, options,
                                   command=" ".join(["adnode", *sys.argv[1:]]),
                                   kinds=args.kinds, scenarios=args.scenarios))


def _cmd_eval_sphero(args: argparse.Namespace) -> int:
    from adnode_ros.eval.table4 import LAYOUTS, MODELS, TASKS, Table4Options
    from adnode_ros.eval.table4_run import run_table4
    from adnode_ros.graph import parse_node_params
    from adnode_ros.training.workflow import set_threads

    set_threads(args.threads)
    options = Table4Options(
        runs=args.runs, resume=args.resume, quick=args.quick, hardware=args.hardware,
        layouts=tuple(args.layouts or LAYOUTS), tasks=tuple(args.tasks or TASKS),
        models=tuple(args.kinds or MODELS),
        camera=tuple(args.camera_size) if args.camera_size else None,
        toy_name=args.toy_name or "", log_dir=args.log_dir,
        params_files=parse_node_params(args.node_params))
    return _print_report(run_table4(args.models, args.out, options,
                                    command=" ".join(["adnode", *sys.argv[1:]])))


def _add_eval_run_options(q: argparse.ArgumentParser) -> None:
    q.add_argument("--models", default="models",
                   help="checkpoint root holding <robot>/<kind>/ (or <kind>/) folders")
    q.add_argument("--runs", type=int, help="seeds per scenario (default: the scenario's list; "
                   "more continue the count)")
    q.add_argument("--resume", action="store_true",
                   help="keep the raw results and skip the episodes already recorded")
    q.add_argument("--quick", action="store_true",
                   help="2 seeds, short step limits, 64 MPPI samples (a smoke test)")
    q.add_argument("--out", help="output folder (default results, or results/quick)")
    q.add_argument("--threads", type=int, default=0, help="torch threads (0 = default)")


def _add_batch_options(q: argparse.ArgumentParser) -> None:
    from adnode_ros.eval.batch import DEFAULT_BATCH
    from adnode_ros.eval.tables import DEFAULT_BLOCK

    defaults = ", ".join(f"{robot} {b}" for robot, b in DEFAULT_BATCH.items())
    q.add_argument("--batch", type=int, default=None,
                   help=f"episodes of a cell run together (one batched MPPI; default per robot, "
                   f"measured: {defaults}; benchmarks/README.md); 1 = one after the other")
    q.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                   help="send the episodes as Ray tasks: to the cluster at ADDRESS, or to a "
                   "local Ray without one (the online rows run here)")
    q.add_argument("--block", type=int, default=DEFAULT_BLOCK,
                   help=f"seeds per Ray task (default {DEFAULT_BLOCK})")


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """``eval model | decoding | run | table1 … table7 | online | sphero | report |
    batch-check``."""
    p = sub.add_parser("eval", help="evaluate models")
    eval_sub = p.add_subparsers(dest="eval_command", required=True)
    q = eval_sub.add_parser("model", help="multi-step prediction error on a test bag")
    q.add_argument("robot", choices=["diffdrive", "quadrotor", "msd", "sphero"])
    q.add_argument("--data", nargs="+", required=True, help="test bag folder(s)")
    q.add_argument("--models", help="checkpoint root (default models/<robot>)")
    q.add_argument("--model", nargs="*", help="kinds to evaluate (default: all found)")
    q.add_argument("--horizon", type=int, default=20)
    q.add_argument("--state-topic", default="/sim/ground_truth",
                   help="state topic (/robot/odom: the camera pipeline's estimates)")
    q.add_argument("--out", help="output folder (default results/prediction/<robot>)")
    q.add_argument("--threads", type=int, default=0)
    q.set_defaults(func=_cmd_eval_model)
    q = eval_sub.add_parser("decoding", help="diffdrive: raw vs nearest latent decoding of "
                            "history checkpoints on the validation split and the held-out "
                            "texture-switch windows (how the decoding is chosen)")
    q.add_argument("checkpoints", nargs="+", help="adnode_p2 / mlp_p2 checkpoint directories")
    q.add_argument("--data", nargs="+", required=True, help="the training bag(s)")
    q.add_argument("--out", help="also write the table to this markdown file")
    q.add_argument("--threads", type=int, default=1)
    q.set_defaults(func=_cmd_eval_decoding)
    q = eval_sub.add_parser("run", help="closed-loop episodes of one scenario file")
    q.add_argument("--scenario", required=True, help="scenario YAML (config/scenarios/*.yaml)")
    q.add_argument("--model", nargs="+", required=True,
                   help="kinds: mlp_p1 mlp_p2 cadm meta fixed_node adnode_p1 adnode_p2")
    _add_eval_run_options(q)
    _add_batch_options(q)
    q.set_defaults(func=_cmd_eval_run)
    _add_table_parsers(eval_sub)
    _add_sphero_parser(eval_sub)
    q = eval_sub.add_parser("report", help="RESULTS.md from the tables' summaries and raw "
                            "results, with the acceptance criteria checked")
    q.add_argument("--results", default="results", help="folder the table commands wrote")
    q.add_argument("--models", default="models", help="checkpoint root the tables ran with")
    q.add_argument("--out", default="RESULTS.md", help="the report file")
    q.set_defaults(func=_cmd_eval_report)
    q = eval_sub.add_parser("batch-check", help="a table's batched records against its "
                            "--batch 1 records, cell by cell (statistics, flipped episodes)")
    q.add_argument("table", choices=["table1", "table2", "table3", "table5", "table6",
                                     "table7", "online"])
    q.add_argument("--results", default="results", help="folder holding raw/<table>/")
    q.add_argument("--models", default="models", help="checkpoint root the table ran with")
    q.add_argument("--batch", type=int, default=None, help="the batched run's B (default: "
                   "each row's default)")
    q.add_argument("--out", help="also write the markdown here")
    q.set_defaults(func=_cmd_eval_batch_check)


def _add_table_parsers(eval_sub: argparse._SubParsersAction) -> None:
    """One sub-command per paper table (and the online experiment)."""
    for table, what in (("table1", "diff-drive, radial friction"),
                        ("table2", "diff-drive, time-varying friction"),
                        ("table3", "quadrotor, sinusoidal and fan winds (+ oracle, online)"),
                        ("table5", "diff-drive, piecewise-constant layouts"),
                        ("table6", "quadrotor, piecewise-constant wind (+ oracle, online)"),
                        ("table7", "mass-spring-damper regimes"),
                        ("online", "quadrotor online learning in a 3.5 N wind, adapted vs not")):
        name = "experiment" if table == "online" else table.replace("table", "Table ")
        q = eval_sub.add_parser(table, help=f"the paper's {name}: {what}")
        _add_eval_run_options(q)
        _add_batch_options(q)
        q.add_argument("--kinds", nargs="+", help="only these model rows (e.g. to run a table's "
                       "rows in parallel processes; the summary keeps the other rows, read "
                       "from their records)")
        q.add_argument("--scenarios", nargs="+", help="only these columns, by scenario file "
                       "(e.g. table3_hover_fan.yaml: cells whose scenario changed)")
        q.add_argument("--summary-only", action="store_true",
                       help="write the summary from the episodes already recorded and run "
                       "none (cells still missing runs say how many they have)")
        q.set_defaults(func=_cmd_eval_table)


def _add_sphero_parser(eval_sub: argparse._SubParsersAction) -> None:
    """``eval sphero``: Table 4 through the graph."""
    q = eval_sub.add_parser("sphero", help="the paper's Table 4: Sphero goal reaching and "
                            "path tracking on two friction layouts, fixed NODE vs AD-NODE (P2), "
                            "through the ROS graph (the sim stand-in, or --hardware)")
    _add_eval_run_options(q)
    q.add_argument("--hardware", action="store_true",
                   help="run the sphero graph on a real Sphero BOLT (realtime; you place the "
                   "robot before each run; results under results/hardware by default)")
    q.add_argument("--layouts", nargs=2, metavar=("LAYOUT1", "LAYOUT2"),
                   help="the two layout files (default layout1 layout2 of "
                   "config/sphero_layouts; on hardware your table's hand-labelled ones)")
    q.add_argument("--tasks", nargs="+", choices=["goal", "path"], help="only these tasks")
    q.add_argument("--kinds", nargs="+", choices=["fixed_node", "adnode_p2"],
                   help="only these model rows")
    q.add_argument("--camera-size", type=int, nargs=2, metavar=("W", "H"),
                   help="stand-in camera image, px (default 640 480; --quick 320 240)")
    q.add_argument("--toy-name", help="hardware: the BOLT's name (default: sphero_driver.yaml)")
    q.add_argument("--log-dir", default="out/eval_sphero",
                   help="node logs, one folder per episode (default out/eval_sphero)")
    q.add_argument("--node-params", action="append", default=[], metavar="NODE=FILE",
                   help="a further params file for one node of the graph (as adnode graph "
                   "--node-params: your calibrated tracker, camera, robot)")
    q.set_defaults(func=_cmd_eval_sphero)
