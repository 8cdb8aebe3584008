"""``adnode bench planner --threads 1`` of the code before a renovation and of the code now,
alternating on this machine, and the ratio of their ours/floor per case.

    python scripts/bench_planner_alternating.py --pairs 3     # before, after, before, after, …

The "before" code is the worktree scripts/renovation_side_by_side.py made (``--work``), run
with its package first on PYTHONPATH; "after" is this checkout. Each run prints its table;
ours/floor (wall) is read from it per case, and the medians over the pairs are printed with
their ratio (after / before). pytorch_mppi's column is left out (``--no-pytorch-mppi``): it is
not what the renovation changed.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from renovation_side_by_side import BEFORE, REPO, cpu_name, side_tree  # noqa: E402

#: A row of bench planner's wall-clock table: | case | N | H | floor | ours med | ours p99 |
#: ours/floor | …
ROW = re.compile(r"^\| (\w+) +\| \d+ +\| \d+ +\| ([\d.]+) +\| ([\d.]+) +\| [\d.]+ +\| "
                 r"([\d.]+) +\|")


def run(tree: Path, extra: list[str]) -> dict[str, tuple[float, float, float]]:
    """One bench run of the code in ``tree``: {case: (floor, ours median, ours/floor)}, wall
    clock, ms."""
    env = {**os.environ, "PYTHONPATH": str(tree / "src" / "adnode_ros")}
    cmd = [sys.executable, "-c", "import sys; from adnode_ros.cli import main; sys.exit(main())",
           "bench", "planner", "--threads", "1", "--no-pytorch-mppi", *extra]
    out = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, check=True)
    print(out.stdout, flush=True)
    ratios = {}
    for line in out.stdout.splitlines():   # the wall-clock table comes first
        if (m := ROW.match(line)) and m.group(1) not in ratios:
            ratios[m.group(1)] = tuple(float(m.group(i)) for i in (2, 3, 4))
    if not ratios:
        raise SystemExit(f"no table rows in the output of {' '.join(cmd)}:\n{out.stdout}")
    return ratios


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--before", default=BEFORE)
    ap.add_argument("--work", type=Path, default=REPO / "out" / "side_by_side")
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("bench_args", nargs="*", help="more bench planner options (after --)")
    args = ap.parse_args()
    args.work = args.work.resolve()
    before, before_commit, _ = side_tree("before", args.before, args.work)
    after, after_commit, dirty = side_tree("after", args.before, args.work)
    runs: dict[str, list[dict[str, tuple[float, float, float]]]] = {"before": [], "after": []}
    for i in range(args.pairs):
        for side, tree in (("before", before), ("after", after)):
            print(f"== pair {i + 1}, {side}", flush=True)
            runs[side].append(run(tree, args.bench_args))
    print(f"\n{cpu_name()}, {os.cpu_count()} cores; before {before_commit}, after "
          f"{after_commit}{' (uncommitted changes)' if dirty else ''}; {args.pairs} alternating "
          "pairs, wall clock, medians over the runs")
    print("| case | floor ms before / after | ours ms before / after | ours/floor before / "
          "after | after / before: ours/floor, ours ms |")
    print("|---|---|---|---|---|")
    for case in runs["before"][0]:
        b = [statistics.median(r[case][i] for r in runs["before"]) for i in (0, 1, 2)]
        a = [statistics.median(r[case][i] for r in runs["after"]) for i in (0, 1, 2)]
        print(f"| {case} | {b[0]:.2f} / {a[0]:.2f} | {b[1]:.2f} / {a[1]:.2f} | {b[2]:.2f} / "
              f"{a[2]:.2f} | {a[2] / b[2]:.3f}, {a[1] / b[1]:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
