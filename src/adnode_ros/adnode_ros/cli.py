"""The ``adnode`` command: one CLI for the project (sim, demo, collect, train, eval, bag, …).

Each sub-command parses its arguments here and calls the ROS-free core; only ``demo`` (and
later ``graph``) start ROS processes.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from adnode_ros.eval.tables import RunOptions, TableReport


def _cmd_sim(args: argparse.Namespace) -> int:
    from adnode_ros.robots import get_robot
    from adnode_ros.sim.headless import read_commands, run_headless
    from adnode_ros.sim.plotting import plot_trajectory
    from adnode_ros.sim.session import SimBridgeSettings

    spec = get_robot(args.robot)
    if args.commands:
        commands = read_commands(args.commands, spec.nu)
    else:
        commands = np.array(args.command if args.command else spec.safe_action, dtype=float)
        if commands.shape != (spec.nu,):
            raise ValueError(f"--command needs {spec.nu} values {spec.action_labels}")
    settings = SimBridgeSettings(
        robot=args.robot, field=args.field, field_period_steps=args.field_period,
        wind=args.wind, wind_x=args.wind_x, mass=args.mass, mass_regime=args.regime,
        seed=args.seed, initial_state=tuple(args.initial_state or ()), camera_enabled=False)
    states, actions, _ = run_headless(settings, commands, args.steps)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    plot_trajectory(states, spec, out, title=f"{args.robot}: {args.steps} steps, seed {args.seed}")
    if args.csv:
        header = ",".join(spec.state_labels + spec.action_labels)
        rows = np.concatenate([states[:-1], actions], axis=1)
        np.savetxt(args.csv, rows, delimiter=",", header=header, comments="")
    print(f"final state {np.round(states[-1], 4).tolist()}; plot: {out}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from adnode_ros.demo import run_demo

    return run_demo(out_dir=Path(args.out), steps=args.steps, field=args.field, seed=args.seed,
                    model=args.model, bound_steps=args.bound_steps)


def _cmd_graph(args: argparse.Namespace) -> int:
    from adnode_ros.graph import graph_nodes, parse_node_params, run_graph

    if args.layout and args.name not in ("sim_sphero", "sphero"):
        raise ValueError("--layout applies to the Sphero graphs (sim_sphero, sphero)")
    if args.layout and args.part == "planner":
        raise ValueError("--layout applies to the robot part (bridge, labeler, driver)")
    nodes = {n.executable for n in graph_nodes(args.name, bool(args.record), args.driver,
                                               args.part)}
    overrides: dict[str, dict] = {}
    if args.model:
        if not nodes & {"latent_inference", "mppi_planner"}:
            raise ValueError(f"--model needs the planner: graph {args.name} with --driver "
                             "mppi" + (", --part planner" if args.part else ""))
        overrides = {"latent_inference": {"model_path": args.model},
                     "mppi_planner": {"model_path": args.model}}
    if args.record:
        overrides["bag_recorder"] = {"output": args.record}
    if args.layout:
        for node in ("sim_bridge", "texture_labeler", "random_driver"):
            if node in nodes:
                overrides.setdefault(node, {})["layout"] = args.layout
    log_dir = Path(args.log_dir or f"out/graph/{args.name}"
                   + (f"_{args.part}" if args.part else ""))
    return run_graph(args.name, log_dir, overrides, record=bool(args.record),
                     driver=args.driver, params_files=parse_node_params(args.node_params),
                     respawn=args.respawn, respawn_delay_s=args.respawn_delay,
                     exit_on_node_exit=args.exit_on_node_exit, part=args.part)


def _cmd_collect_sphero(args: argparse.Namespace) -> int:
    from adnode_ros.collect.sphero import SpheroCollectSettings, collect_sphero

    width, height = args.camera_size
    settings = SpheroCollectSettings(
        layouts=tuple(args.layouts), episodes=args.trajectories or 20, steps=args.steps,
        seed=args.seed, test_set=args.test_set, hold_steps=args.action_hold or 5,
        camera_width=width, camera_height=height)
    report = collect_sphero(args.out, settings, split_duration_s=args.split_s)
    print(f"wrote {report.path}: pairs per layout {report.pairs}, {report.lost_frames} states "
          f"lost, boundary rule on {report.return_steps} steps, /robot/odom position RMSE "
          f"{1e3 * report.odom_position_rmse_m:.2f} mm")
    return 0


def _cmd_collect(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from adnode_ros.collect.simulated import POLICIES, collect
    from adnode_ros.robots import get_robot

    if args.robot == "sphero":
        return _cmd_collect_sphero(args)
    policy = None
    if args.action_hold and args.robot != "diffdrive":
        raise ValueError("--action-hold applies to the diffdrive policy (the quadrotor and "
                         "mass-spring-damper policies re-draw their actions already)")
    if args.camera and args.robot != "diffdrive":
        raise ValueError("--camera applies to the diffdrive (the robot with an overhead camera)")
    if args.action_hold or args.camera:
        base = POLICIES["diffdrive"][args.test_set]
        policy = replace(base, action_hold=args.action_hold or base.action_hold,
                         camera=args.camera).make(get_robot("diffdrive"))
    if args.wind_range:
        if args.robot != "quadrotor":
            raise ValueError("--wind-range applies to the quadrotor policy")
        ranges = {}
        for axis, low, high in args.wind_range:
            if axis not in ("x", "y", "z") or not float(low) <= float(high):
                raise ValueError(f"--wind-range needs an axis x, y or z and LOW <= HIGH (N), "
                                 f"got {axis} {low} {high}")
            ranges[f"wind_{axis}_range"] = (float(low), float(high))
        policy = replace(POLICIES["quadrotor"][args.test_set], **ranges).make(
            get_robot("quadrotor"))
    out = collect(args.robot, args.out, args.trajectories or 200, args.seed,
                  test_set=args.test_set,
                  policy=policy, split_duration_s=args.split_s, camera=args.camera)
    print(f"wrote {out}")
    return 0


def _train_sweep_task(job: dict) -> tuple[list, dict[str, bytes]]:
    """One task of ``adnode train --seeds``: ``train_kinds`` for one seed and one kind (with
    the requested kinds that build on its Phase 1 model, which need it in the same call) into
    a temp dir; returns the records and the written files ({path relative to the seed's
    directory: bytes}), which the driver writes (docs/architecture.md: the driver is the only
    writer)."""
    import tempfile

    from adnode_ros.training.workflow import set_threads, train_kinds

    set_threads(job["threads"])
    with tempfile.TemporaryDirectory(prefix="adnode_train_") as tmp:
        records = train_kinds(job["robot"], job["kinds"], job["data"], tmp, seed=job["seed"],
                              progress=job["progress"], **job["options"])
        files = {str(f.relative_to(tmp)): f.read_bytes()
                 for f in sorted(Path(tmp).rglob("*")) if f.is_file()}
    return records, files


def _cmd_train(args: argparse.Namespace) -> int:
    import os

    from adnode_ros.training.train import PHASE1_OF
    from adnode_ros.training.workflow import set_threads, train_kinds

    set_threads(args.threads)
    out = Path(args.out or f"models/{args.robot}")
    options = dict(profile=args.profile, val_fraction=args.val_fraction, device=args.device,
                   state_topic=args.state_topic, env_topic=args.env_topic,
                   latent_decoding=args.latent_decoding, split_seed=args.split_seed)
    header = "| kind | train windows | epochs | time (s) | val position RMSE @H (m) |"
    if args.seeds is None:
        if args.ray is not None:
            raise ValueError("--ray runs a --seeds sweep: give --seeds")
        records = train_kinds(args.robot, args.model, args.data, out, seed=args.seed,
                              **options)
        print(header)
        print("|---|---|---|---|---|")
        for r in records:
            print(f"| {r.kind} | {r.train_windows} | {r.epochs} | {r.seconds:.0f} | "
                  f"{r.val_rmse_position:.4f} |")
        return 0
    if len(set(args.seeds)) != len(args.seeds):
        raise ValueError(f"--seeds {' '.join(map(str, args.seeds))}: a seed repeats")
    from adnode_ros.dynamics import KINDS

    unknown = [k for k in args.model if k not in KINDS]
    if unknown:
        raise ValueError(f"unknown model kind(s) {unknown}; choose from {', '.join(KINDS)}")
    missing = [d for d in args.data if not Path(d).is_dir()]
    if missing:
        raise ValueError(f"--data: no bag folder {', '.join(missing)}")
    # one task per (seed, Phase 1 family): adnode_p2 / fixed_node train with adnode_p1,
    # mlp_p2 with mlp_p1, so a dependant reuses the state net trained in its own call
    families: dict[str, list[str]] = {}
    for kind in dict.fromkeys(args.model):
        families.setdefault(PHASE1_OF.get(kind, (kind,))[0], []).append(kind)
    data = [str(Path(d).resolve()) for d in args.data]   # the same paths on every node
    jobs = [{"robot": args.robot, "kinds": kinds, "data": data, "seed": seed,
             "threads": args.threads, "progress": args.ray is None, "options": options}
            for seed in args.seeds for kinds in families.values()]
    try:
        if args.ray is None:
            finished = ((i, _train_sweep_task(job)) for i, job in enumerate(jobs))
        else:
            from adnode_ros.cluster import map_unordered

            finished = map_unordered(_train_sweep_task, jobs, args.ray or None,
                                     num_cpus=max(args.threads, 1), desc=f"train {args.robot}")
        print(f"| seed {header}")
        print("|---|---|---|---|---|---|", flush=True)
        for i, (records, files) in finished:
            seed_dir = out / f"seed{jobs[i]['seed']}"
            for name, content in files.items():   # temp name + rename, as save_model does
                target = seed_dir / name
                target.parent.mkdir(parents=True, exist_ok=True)
                target.with_name(target.name + ".tmp").write_bytes(content)
                os.replace(target.with_name(target.name + ".tmp"), target)
            for r in records:
                print(f"| {jobs[i]['seed']} | {r.kind} | {r.train_windows} | {r.epochs} | "
                      f"{r.seconds:.0f} | {r.val_rmse_position:.4f} |", flush=True)
    except RuntimeError as err:   # Ray missing or unreachable, a task failed (TaskFailed)
        if args.ray is None:
            raise
        index, cause = getattr(err, "index", None), getattr(err, "cause", None)
        if index is not None and cause is not None:   # the variant and its own error
            err = f"seed {jobs[index]['seed']} {' '.join(jobs[index]['kinds'])}: " \
                  f"{type(cause).__name__}: {cause}"
        print(f"adnode train: error: {err}", file=sys.stderr)
        return 1
    return 0


def _cmd_model_decoding(args: argparse.Namespace) -> int:
    from adnode_ros.dynamics import save_with_decoding

    out = save_with_decoding(args.checkpoint, args.decoding, args.out or args.checkpoint)
    print(f"wrote {out} (latent decoding {args.decoding})")
    return 0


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
    from adnode_ros.eval.table4 import LAYOUTS, MODELS, TASKS, Table4Options, run_table4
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


def _cmd_bench(args: argparse.Namespace) -> int:
    from importlib import import_module

    from adnode_ros.bench.options import BENCHES

    module = {name: mod for name, _, _, mod in BENCHES}[args.bench_command]
    return import_module(module).run(args)


def _cmd_calibrate(args: argparse.Namespace) -> int:
    import cv2

    from adnode_ros.perception.calibration import (
        annotate,
        calibrate,
        read_points,
        resolve_config_file,
        summary_note,
        write_tracker_pose,
    )
    from adnode_ros.perception.camera import read_calibration_yaml

    intrinsics = read_calibration_yaml(resolve_config_file(args.camera_info))
    points = read_points(args.points)
    result = calibrate(intrinsics, points)
    print(result.summary(points))
    if args.image:
        frame = cv2.imread(args.image)
        if frame is None:
            raise ValueError(f"{args.image}: cannot read the image")
        out_png = Path(args.annotated or Path(args.image).with_suffix(".calibration.png"))
        cv2.imwrite(str(out_png), annotate(frame, intrinsics, result, points))
        print(f"annotated frame: {out_png}")
    if args.max_error_px and result.rms_px > args.max_error_px:
        raise ValueError(f"reprojection RMS {result.rms_px:.3f} px exceeds --max-error-px "
                         f"{args.max_error_px}; {args.params} left unchanged")
    written = write_tracker_pose(resolve_config_file(args.params), result, args.out,
                                 note=summary_note(result))
    print(f"wrote camera_position / camera_orientation into {written}")
    return 0


def _cmd_bag_info(args: argparse.Namespace) -> int:
    from adnode_ros.data.bag_io import BagReader

    with BagReader(args.bag) as bag:
        info = bag.info()
    print(f"bag:      {info['path']}")
    print(f"storage:  {info['storage']} (rosbag2 version {info['version']}), "
          f"robot {info.get('robot') or '?'}")
    print(f"files:    {len(info['files'])}, {sum(f['bytes'] for f in info['files'])} bytes")
    print(f"duration: {info['duration_s']:.3f} s, {info['message_count']} messages")
    for topic, t in info["topics"].items():
        print(f"  {topic:28s} {t['type']:36s} {t['count']}")
    return 0


def _cmd_bag_plot(args: argparse.Namespace) -> int:
    from adnode_ros.data.bag_plot import plot_bag

    for path in plot_bag(args.bag, args.out):
        print(f"wrote {path}")
    return 0


def _cmd_bag_reindex(args: argparse.Namespace) -> int:
    from adnode_ros.data.bag_reindex import reindex_bag

    report = reindex_bag(args.bag)
    for f in report.files:
        print(f"{f.name}: {f.action}, {f.messages} messages" + (f" ({f.problem})"
                                                                if f.problem else ""))
    print(f"wrote {report.path / 'metadata.yaml'}: {report.message_count} messages in "
          f"{sum(f.action != 'skipped' for f in report.files)} file(s), topics "
          + ", ".join(f"{t} {n}" for t, n in report.topics.items()))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``adnode`` with every sub-command."""
    parser = argparse.ArgumentParser(prog="adnode", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("sim", help="run a simulator headless and plot the trajectory")
    p.add_argument("robot", choices=["diffdrive", "quadrotor", "msd"])
    p.add_argument("--steps", type=int, default=100, help="control steps")
    p.add_argument("--command", type=float, nargs="+",
                   help="one action held for every step (default: the safe action)")
    p.add_argument("--commands", help="CSV with one action per row; the last row is held")
    p.add_argument("--initial-state", type=float, nargs="+", help="initial state [nx]")
    p.add_argument("--field", default="non_slippery", help="diff-drive friction field")
    p.add_argument("--field-period", type=int, default=10,
                   help="time-varying field redraw period, steps")
    p.add_argument("--wind", default="constant", help="quadrotor wind field")
    p.add_argument("--wind-x", type=float, default=0.0, help="constant wind along x, N")
    p.add_argument("--mass", type=float, default=5.0, help="mass-spring-damper mass, kg")
    p.add_argument("--regime", default="", help="mass-spring-damper mass regime")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="out/sim.png", help="trajectory plot (PNG)")
    p.add_argument("--csv", help="also write states and actions as CSV")
    p.set_defaults(func=_cmd_sim)

    p = sub.add_parser("collect", help="run a simulator's collection policy into a bag")
    p.add_argument("robot", choices=["diffdrive", "quadrotor", "msd", "sphero"])
    p.add_argument("--out", required=True, help="bag folder to create (bags/<name>)")
    p.add_argument("--trajectories", type=int, default=None,
                   help="number of trajectories (default 200; sphero: episodes per layout, "
                   "default 20)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--test-set", action="store_true",
                   help="use the test set's sampling parameters")
    p.add_argument("--split-s", type=float, default=None,
                   help="split the .mcap every this many seconds of sim time")
    p.add_argument("--action-hold", type=int, default=0,
                   help="diffdrive: re-draw the random action every N steps (0: one action "
                        "held per trajectory, the paper's protocol); sphero: steps each "
                        "random action is held (0: 5)")
    p.add_argument("--wind-range", nargs=3, action="append", metavar=("AXIS", "LOW", "HIGH"),
                   help="quadrotor: constant training wind along AXIS (x, y, z) drawn from "
                   "U[LOW, HIGH] N per trajectory; repeat per axis (default x -1 1 only)")
    p.add_argument("--camera", action="store_true",
                   help="diffdrive: also record /robot/odom estimated from the rendered camera "
                        "(blob tracker + state estimator, as the graph runs them)")
    p.add_argument("--layouts", nargs="+", default=["bare_table", "all_paper"],
                   help="sphero: texture layouts, one block of episodes each")
    p.add_argument("--steps", type=int, default=100,
                   help="sphero: control steps per episode (random driver, random starts)")
    p.add_argument("--camera-size", type=int, nargs=2, default=[640, 480],
                   metavar=("W", "H"), help="sphero: camera image size, px")
    p.set_defaults(func=_cmd_collect)

    p = sub.add_parser("train", help="train model kinds on bags into checkpoints")
    p.add_argument("robot", choices=["diffdrive", "quadrotor", "msd", "sphero"])
    p.add_argument("--model", nargs="+", required=True,
                   help="kinds: mlp_p1 mlp_p2 cadm meta fixed_node adnode_p1 adnode_p2")
    p.add_argument("--data", nargs="+", required=True, help="training bag folder(s)")
    p.add_argument("--out", help="checkpoint root (default models/<robot>)")
    p.add_argument("--profile", choices=["full", "quick"], default="full")
    seeds = p.add_mutually_exclusive_group()
    seeds.add_argument("--seed", type=int, default=0)
    seeds.add_argument("--seeds", type=int, nargs="+", metavar="K",
                       help="a sweep: train every kind once per seed K into <out>/seed<K>/<kind> "
                            "(a kind with the requested kinds built on its Phase 1 model, "
                            "adnode_p2 / fixed_node on adnode_p1, mlp_p2 on mlp_p1, in one "
                            "task), serially or with --ray as Ray tasks")
    p.add_argument("--val-fraction", type=float, default=0.2)
    p.add_argument("--device", default="cpu", help="cpu or cuda")
    p.add_argument("--threads", type=int, default=0, help="torch threads (0 = default)")
    p.add_argument("--state-topic", default="/sim/ground_truth",
                   help="state topic (/robot/odom for camera-pipeline or hardware bags)")
    p.add_argument("--env-topic", default="/sim/env_factors", help="privileged factors topic")
    p.add_argument("--split-seed", type=int, default=None,
                   help="seed of the validation split (default: --seed)")
    p.add_argument("--latent-decoding", choices=["raw", "nearest"], default=None,
                   help="adnode_p2 / mlp_p2: latent returned to the planner — nearest = the "
                        "nearest training latent g(e) (default), raw = h's output (the paper)")
    p.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                   help="with --seeds: run the variants as Ray tasks, on a local Ray (no "
                        "ADDRESS) or on the cluster whose head is ADDRESS (HOST:PORT of `ray "
                        "start --head`); the bags must be at the same paths on every node, "
                        "checkpoints come back to this process, which writes them")
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("model", help="inspect or re-save checkpoints")
    model_sub = p.add_subparsers(dest="model_command", required=True)
    q = model_sub.add_parser("decoding", help="save a checkpoint with another latent decoding "
                             "(adnode_p2 / mlp_p2: raw = h's output, nearest = the nearest "
                             "training latent)")
    q.add_argument("checkpoint", help="checkpoint directory")
    q.add_argument("decoding", choices=["raw", "nearest"])
    q.add_argument("--out", help="directory of the copy (default: in place)")
    q.set_defaults(func=_cmd_model_decoding)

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
                       "rows in parallel processes; a last run without it summarises them all)")
        q.add_argument("--scenarios", nargs="+", help="only these columns, by scenario file "
                       "(e.g. table3_hover_fan.yaml: cells whose scenario changed)")
        q.add_argument("--summary-only", action="store_true",
                       help="write the summary from the episodes already recorded and run "
                       "none (cells still missing runs say how many they have)")
        q.set_defaults(func=_cmd_eval_table)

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

    p = sub.add_parser("bag", help="inspect bags")
    bag_sub = p.add_subparsers(dest="bag_command", required=True)
    q = bag_sub.add_parser("info", help="topics, types, counts and duration of a bag")
    q.add_argument("bag")
    q.set_defaults(func=_cmd_bag_info)
    q = bag_sub.add_parser("reindex", help="rebuild metadata.yaml from the .mcap files and "
                           "recover a split a killed recorder left unfinished (the original "
                           "is kept as <file>.damaged)")
    q.add_argument("bag")
    q.set_defaults(func=_cmd_bag_reindex)
    q = bag_sub.add_parser("plot", help="PNG figures of a bag: the path coloured by the "
                           "environment factor, and the latent, factors and commands over time")
    q.add_argument("bag")
    q.add_argument("--out", help="folder for the figures (default <bag>_plots beside it)")
    q.set_defaults(func=_cmd_bag_plot)

    p = sub.add_parser("bench", help="benchmarks that print tables (benchmarks/README.md)")
    bench_sub = p.add_subparsers(dest="bench_command", required=True)
    from adnode_ros.bench.options import BENCHES

    for name, help_text, add_arguments, _ in BENCHES:
        q = bench_sub.add_parser(name, help=help_text)
        add_arguments(q)
        q.set_defaults(func=_cmd_bench)

    p = sub.add_parser("graph", help="start a node graph as processes (what ros2 launch "
                       "<name>.launch.py does): a node that exits is reported and the others "
                       "keep running; Ctrl-C stops it, the recorder last")
    p.add_argument("name", choices=["sim_diffdrive", "sim_quadrotor", "sphero", "sim_sphero"])
    p.add_argument("--model", help="checkpoint directory for latent_inference and mppi_planner "
                   "(default: their params files)")
    p.add_argument("--record", metavar="BAG", help="also run bag_recorder into this bag folder")
    p.add_argument("--layout", help="Sphero graphs: texture layout of the bridge (stand-in), "
                   "texture_labeler and random_driver (bare_table, all_paper, layout1, layout2 "
                   "or a file: on hardware, your table's hand-labelled layout)")
    p.add_argument("--driver", choices=["random", "mppi"],
                   help="sim_diffdrive and the Sphero graphs: who drives /cmd_vel, "
                   "random_driver (data collection; the Sphero graphs' default) or "
                   "latent_inference + mppi_planner (sim_diffdrive's default)")
    p.add_argument("--part", choices=["robot", "planner"],
                   help="one part of the graph split over two hosts (README \"Running the "
                   "graph on two machines\"): robot = bridge or drivers, camera pipeline, "
                   "recorder; planner = latent_inference + mppi_planner (default: the whole "
                   "graph)")
    p.add_argument("--respawn", action="store_true",
                   help="restart a node that exits, --respawn-delay s later (launch's "
                   "respawn=True)")
    p.add_argument("--respawn-delay", type=float, default=2.0, metavar="S",
                   help="wall seconds before a respawn (default 2)")
    p.add_argument("--exit-on-node-exit", action="store_true",
                   help="stop the whole graph when one node exits (launch's on_exit "
                   "Shutdown)")
    p.add_argument("--node-params", action="append", default=[], metavar="NODE=FILE",
                   help="a further params file for one node, read after the graph's own (e.g. "
                   "camera_blob_tracker=my_tracker.yaml from adnode calibrate, "
                   "sphero_driver=my_sphero.yaml); repeat for more")
    p.add_argument("--log-dir", help="node logs (default out/graph/<name>, with --part "
                   "out/graph/<name>_<part>)")
    p.set_defaults(func=_cmd_graph)

    p = sub.add_parser("calibrate", help="camera pose from >= 4 known table points "
                       "(cv2.solvePnP) into the tracker's params file")
    p.add_argument("--points", required=True,
                   help="YAML: points: [{name, world: [x, y(, z)] m in odom, pixel: [u, v]}]")
    p.add_argument("--camera-info", default="overhead_camera.yaml",
                   help="the camera_calibration YAML camera_driver publishes (intrinsics)")
    p.add_argument("--params", required=True,
                   help="camera_blob_tracker params file to update in place (e.g. a copy of "
                   "config/camera_blob_tracker.yaml for your camera)")
    p.add_argument("--out", help="write the updated params file here instead of in place")
    p.add_argument("--image", help="a camera frame: saves it with the points and their "
                   "reprojections drawn")
    p.add_argument("--annotated", help="where to save the annotated frame "
                   "(default <image>.calibration.png)")
    p.add_argument("--max-error-px", type=float, default=0.0,
                   help="refuse to write when the RMS reprojection error exceeds this (0: off)")
    p.set_defaults(func=_cmd_calibrate)

    p = sub.add_parser("demo", help="the diff-drive graph (camera, tracker, estimator, latent, "
                       "MPPI) reaching the goal in lock-step")
    p.add_argument("--out", default="out/demo", help="output folder (bag, trajectory PNG, logs)")
    p.add_argument("--model", default="models/diffdrive/adnode_p2",
                   help="checkpoint directory of the dynamics model")
    p.add_argument("--steps", type=int, default=150, help="control-step limit")
    p.add_argument("--bound-steps", type=int, default=120,
                   help="exit 1 unless the robot is within 10 mm of the goal by this step "
                   "(the README's claim for the shipped model; 0: any step within --steps)")
    p.add_argument("--field", default="radial", help="friction field")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=_cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``adnode``: errors print one line and exit non-zero."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, OSError) as exc:
        print(f"adnode {args.command}: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
