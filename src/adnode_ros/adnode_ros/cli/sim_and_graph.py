"""``adnode sim``, ``demo``, ``graph`` and ``calibrate``: a simulator headless, the closed-loop
demo, a node graph as processes, the camera's pose."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from adnode_ros.viewer.settings import DEFAULT_PORT as DEFAULT_VIEW_PORT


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
                    model=args.model, bound_steps=args.bound_steps, view=args.view)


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
                     exit_on_node_exit=args.exit_on_node_exit, part=args.part,
                     view=args.view, compose=not args.separate)


def _cmd_view_layout(args: argparse.Namespace) -> int:
    from adnode_ros.viewer.layout import layout_json

    text = layout_json(args.robot)
    if args.out:
        Path(args.out).write_text(text, encoding="utf-8")
        print(f"wrote {args.out}")
    else:
        print(text, end="")
    return 0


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


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """``sim``, ``graph``, ``calibrate``, ``demo``."""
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

    _add_graph_parser(sub)

    p = sub.add_parser("view", help="the live view's files (adnode graph --view serves it)")
    view_sub = p.add_subparsers(dest="view_command", required=True)
    q = view_sub.add_parser("layout", help="the Foxglove layout of the live view (JSON; the "
                            "shipped ones are docs/viewer/foxglove_<robot>.json)")
    q.add_argument("--robot", default="diffdrive",
                   choices=["diffdrive", "sphero", "quadrotor", "msd"])
    q.add_argument("--out", help="write it to this file (default: print it)")
    q.set_defaults(func=_cmd_view_layout)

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
    _add_view_argument(p)
    p.set_defaults(func=_cmd_demo)


def _add_view_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--view", nargs="?", type=int, const=DEFAULT_VIEW_PORT, metavar="PORT",
                   help="also serve the graph live over the Foxglove WebSocket protocol on "
                   f"PORT (default {DEFAULT_VIEW_PORT}; live_view node, in the robot part) and "
                   "let the planner publish its rollout markers (/mppi/rollouts): open "
                   "ws://localhost:PORT in Foxglove with docs/viewer/foxglove_<robot>.json")


def _add_graph_parser(sub: argparse._SubParsersAction) -> None:
    """``graph``: a node graph as processes."""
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
    _add_view_argument(p)
    p.add_argument("--separate", action="store_true",
                   help="one process per node; by default the camera pipeline, "
                   "latent_inference and mppi_planner run in one process on one executor "
                   "(node_container: fewer hops, lower latency), so a crash, and --respawn, "
                   "take that whole container")
    p.add_argument("--log-dir", help="node logs (default out/graph/<name>, with --part "
                   "out/graph/<name>_<part>)")
    p.set_defaults(func=_cmd_graph)
