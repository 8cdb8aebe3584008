"""The ``adnode`` command: one CLI for the project (sim, demo, collect, train, eval, bag, …).

Each sub-command parses its arguments here and calls the ROS-free core; only ``demo`` (and
later ``graph``) start ROS processes.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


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

    return run_demo(out_dir=Path(args.out), steps=args.steps, field=args.field, seed=args.seed)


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

    p = sub.add_parser("demo", help="closed-loop diff-drive demo through the ROS graph")
    p.add_argument("--out", default="out/demo", help="output folder (trajectory PNG)")
    p.add_argument("--steps", type=int, default=150, help="control-step limit")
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
