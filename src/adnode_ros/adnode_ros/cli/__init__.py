"""The ``adnode`` command: one CLI for the project (sim, demo, collect, train, eval, bag, …).

Each sub-command's parser sits next to the command it serves, one module per group
(``sim_and_graph``, ``data_commands``, ``training_commands``, ``eval_commands``,
``bench_commands``); every command calls the ROS-free core, only ``demo``, ``graph`` and
``eval sphero`` start ROS processes.
"""

from __future__ import annotations

import argparse
import sys

from adnode_ros.cli import (
    bench_commands,
    data_commands,
    eval_commands,
    sim_and_graph,
    training_commands,
)

#: The groups in the order ``adnode --help`` lists them.
GROUPS = (sim_and_graph, data_commands, training_commands, eval_commands, bench_commands)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``adnode`` with every sub-command."""
    parser = argparse.ArgumentParser(prog="adnode", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for group in GROUPS:
        group.add_parsers(sub)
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
