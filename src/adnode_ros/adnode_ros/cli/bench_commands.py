"""``adnode bench``: the benchmarks (their options live in bench/options.py)."""

from __future__ import annotations

import argparse


def _cmd_bench(args: argparse.Namespace) -> int:
    from importlib import import_module

    from adnode_ros.bench.options import BENCHES

    module = {name: mod for name, _, _, mod in BENCHES}[args.bench_command]
    return import_module(module).run(args)


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """``bench planner | graph | train | eval``."""
    p = sub.add_parser("bench", help="benchmarks that print tables (benchmarks/README.md)")
    bench_sub = p.add_subparsers(dest="bench_command", required=True)
    from adnode_ros.bench.options import BENCHES

    for name, help_text, add_arguments, _ in BENCHES:
        q = bench_sub.add_parser(name, help=help_text)
        add_arguments(q)
        q.set_defaults(func=_cmd_bench)
