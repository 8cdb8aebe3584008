"""``adnode collect`` and ``adnode bag``: collection policies into bags; bag info, reindex and
plots."""

from __future__ import annotations

import argparse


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


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """``collect`` and ``bag info | reindex | plot``."""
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
