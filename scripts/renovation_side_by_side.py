"""Run the evaluation of the code before a renovation and of the code now, side by side on this
machine, and write which episode records are equal (every field but the timing ones).

    python scripts/renovation_side_by_side.py                 # before = BEFORE, after = HEAD
    python scripts/renovation_side_by_side.py --only before   # one side (e.g. early, in the
    python scripts/renovation_side_by_side.py --only after    # background), the other later

The "before" code is a detached git worktree of ``--before`` under ``--work``; the "after" code
is this checkout (its HEAD and whether it has uncommitted changes go into the report). Each
side runs the same ``adnode eval`` commands (:data:`PARTS`) as subprocesses with the side's
package first on PYTHONPATH and the side's tree as the working directory, one torch thread, and
keeps its raw records under ``--work/<side>-src<package tree>/<part>/`` (the git tree of
src/adnode_ros, so a commit of docs or scripts keeps them); a part whose records exist is not run
again (delete its folder to re-run it). The report compares the records episode by
episode: the key is (table file, scenario, model, seed); every field but
:data:`TIMING_FIELDS` must be equal, floats bit for bit (the JSON text of a float is its
shortest repr, so equal text is equal bits).

Float32 results are only comparable on one CPU: run both sides on the same machine (the report
names its CPU). The Table 4 part runs through the ROS graph, whose lock-step waits are wall
time: run it on a quiet machine (``--parts table4_goal_graph``; :data:`GRAPH_NOTE`).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: The last commit before the one-step / one-episode-driver renovation (issue 29).
BEFORE = "8f64e78"
#: Record fields that measure time, not behaviour: not compared. ``effective_samples_median``
#: (Table 4 through the graph) is the median of the per-step values the goal monitor hears over
#: /diagnostics, so which steps it holds depends on timing: two runs of the code before gave
#: 60.1 and 58.6 for one episode whose trajectory was the same bit for bit.
TIMING_FIELDS = ("wall_s", "planner_compute_ms_median", "effective_samples_median")
#: What was seen of the graph part (printed in the report).
GRAPH_NOTE = (
    "The Table 4 part runs through the lock-step ROS graph, whose waits are wall time. Seen on "
    "2026-12-23 (AMD EPYC): of five runs of it on the code after, two had episodes (1 and 2 of "
    "4) in which the planner's lock-step watchdog fired at stamp 0 (the first odometry had not "
    "reached it 2 s after the first latent) and answered that step with the safe command, so "
    "those episodes differ from step 0 on; both runs started right after other processes had "
    "been stopped. The other three runs of the code after, and four of the code before, were "
    "equal to each other; the records below are from a run on the quiet machine (the start-up "
    "race is the graph's, not the MPPI step's; left open in the notes).")
KINDS7 = ["adnode_p2", "adnode_p1", "fixed_node", "mlp_p1", "mlp_p2", "cadm", "meta"]
#: name -> the ``adnode`` arguments of one part (``--out`` is added per side).
PARTS: dict[str, list[str]] = {
    "table1_goal_serial": ["eval", "table1", "--scenarios", "table1_goal_radial.yaml",
                           "--runs", "10", "--batch", "1", "--kinds", *KINDS7],
    "table1_goal_batch": ["eval", "table1", "--scenarios", "table1_goal_radial.yaml",
                          "--runs", "10", "--kinds", *KINDS7],
    "table2_goal_tv5_serial": ["eval", "table2", "--scenarios", "table2_goal_tv5.yaml",
                               "--runs", "10", "--batch", "1", "--kinds", *KINDS7],
    "table2_goal_tv5_batch": ["eval", "table2", "--scenarios", "table2_goal_tv5.yaml",
                              "--runs", "10", "--kinds", *KINDS7],
    "table1_path_serial": ["eval", "table1", "--scenarios", "table1_path_radial.yaml",
                           "--runs", "3", "--batch", "1", "--kinds", "adnode_p2",
                           "fixed_node", "cadm"],
    "table1_path_batch": ["eval", "table1", "--scenarios", "table1_path_radial.yaml",
                          "--runs", "3", "--kinds", "adnode_p2", "fixed_node", "cadm"],
    "table3_hover_sinusoidal": ["eval", "table3", "--scenarios", "table3_hover_sinusoidal.yaml",
                                "--runs", "2", "--kinds", "adnode_p2", "fixed_node"],
    "table4_goal_graph": ["eval", "sphero", "--tasks", "goal", "--kinds", "adnode_p2",
                          "--runs", "2"],
}


def git(*args: str, cwd: Path = REPO) -> str:
    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True,
                          text=True).stdout.strip()


def cpu_name() -> str:
    try:
        for line in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines():
            if line.startswith("Model name:"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def side_tree(side: str, before: str, work: Path) -> tuple[Path, str, bool]:
    """(source tree, commit, dirty) of ``side``: a worktree of ``before`` or this checkout
    (dirty: uncommitted changes under src/)."""
    if side == "after":
        dirty = bool(git("status", "--porcelain", "--untracked-files=no", "--", "src"))
        return REPO, git("rev-parse", "--short", "HEAD"), dirty
    commit = git("rev-parse", "--short", before)
    tree = work / "trees" / commit
    if not tree.is_dir():
        tree.parent.mkdir(parents=True, exist_ok=True)
        git("worktree", "add", "--detach", str(tree), commit)
    return tree, commit, False


def package_tree(commit: str) -> str:
    """The git tree of the package at ``commit``: the records' folder is keyed by it, so a
    commit that changes only docs or scripts keeps them."""
    return git("rev-parse", "--short", f"{commit}:src/adnode_ros")


def run_side(side: str, before: str, work: Path, parts: list[str]) -> Path:
    tree, commit, dirty = side_tree(side, before, work)
    if dirty:
        raise SystemExit("uncommitted changes under src/: commit them first (the records are "
                         "keyed by the package's git tree)")
    out = work / f"{side}-src{package_tree(commit)}"
    env = {**os.environ, "PYTHONPATH": f"{tree / 'src' / 'adnode_ros'}"
           + (os.pathsep + os.environ["PYTHONPATH"] if os.environ.get("PYTHONPATH") else ""),
           "ROS_DOMAIN_ID": os.environ.get("ROS_DOMAIN_ID", "77")}
    for name in parts:
        dest = out / name
        if (dest / "DONE").exists():
            print(f"[{side} {commit}] {name}: records exist, not run again", flush=True)
            continue
        dest.mkdir(parents=True, exist_ok=True)
        cmd = [sys.executable, "-c", "import sys; from adnode_ros.cli import main; "
               "sys.exit(main())", *PARTS[name], "--threads", "1", "--out", str(dest)]
        if name.startswith("table4"):
            cmd += ["--log-dir", str(dest / "logs")]
        print(f"[{side} {commit}] {name}: {' '.join(PARTS[name])}", flush=True)
        with open(dest / "log.txt", "w") as log:
            rc = subprocess.run(cmd, cwd=tree, env=env, stdout=log, stderr=subprocess.STDOUT)
        if rc.returncode != 0:
            raise SystemExit(f"[{side} {commit}] {name} failed (rc {rc.returncode}); "
                             f"see {dest / 'log.txt'}")
        (dest / "DONE").write_text(commit + "\n")
    return out


def load_records(folder: Path) -> dict[tuple, dict]:
    """(table file, scenario, model, seed) -> the record's fields but the timing ones."""
    records: dict[tuple, dict] = {}
    for path in sorted((folder / "raw").rglob("*.jsonl")):
        if path.parent.name in ("adapted",):
            continue
        for line in path.read_text().splitlines():
            if not line.strip():
                continue
            rec = json.loads(line)
            key = (path.relative_to(folder / "raw").as_posix(), rec.get("scenario"),
                   rec.get("model"), rec.get("seed"))
            records[key] = {k: json.dumps(v, sort_keys=True) for k, v in rec.items()
                            if k not in TIMING_FIELDS}
    return records


def compare(before: Path, after: Path, parts: list[str]) -> tuple[list[str], int, int]:
    lines, equal, total = [], 0, 0
    for name in parts:
        old, new = load_records(before / name), load_records(after / name)
        lines += ["", f"## {name}", "", f"`adnode {' '.join(PARTS[name])} --threads 1`", "",
                  "| records file | scenario | model | seed | fields | steps | result |",
                  "|---|---|---|---|---|---|---|"]
        for key in sorted(set(old) | set(new), key=str):
            a, b = old.get(key), new.get(key)
            total += 1
            if a is None or b is None:
                verdict = "missing before" if a is None else "missing after"
                fields = len(a or b)
            else:
                diff = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
                verdict = "equal" if not diff else "differs: " + ", ".join(diff)
                fields = len(a)
                equal += not diff
            steps = (a or b).get("steps", "")
            lines.append(f"| {key[0]} | {key[1]} | {key[2]} | {key[3]} | {fields} | {steps} | "
                         f"{verdict} |")
    return lines, equal, total


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--before", default=BEFORE, help=f"the code before (default {BEFORE})")
    ap.add_argument("--work", type=Path, default=REPO / "out" / "side_by_side",
                    help="worktree and records folder (default out/side_by_side)")
    ap.add_argument("--out", type=Path, default=REPO / "results" / "renovation_side_by_side.md")
    ap.add_argument("--only", choices=("before", "after"), help="run one side, write no report")
    ap.add_argument("--parts", nargs="+", choices=list(PARTS), default=list(PARTS))
    args = ap.parse_args()
    args.work = args.work.resolve()   # the sides run in their own trees
    sides = [args.only] if args.only else ["before", "after"]
    folders = {side: run_side(side, args.before, args.work, args.parts) for side in sides}
    if args.only:
        return 0
    lines, equal, total = compare(folders["before"], folders["after"], args.parts)
    _, before_commit, _ = side_tree("before", args.before, args.work)
    _, after_commit, _ = side_tree("after", args.before, args.work)
    head = ["# Renovation side by side: the evaluation's records before and after", "",
            f"Made by `python scripts/renovation_side_by_side.py` on "
            f"{datetime.date.today().isoformat()}, one machine: **{cpu_name()}**, "
            f"{os.cpu_count()} cores, one torch thread per run. Before: `{before_commit}` "
            f"(package tree `{package_tree(before_commit)}`); after: `{after_commit}` (package "
            f"tree `{package_tree(after_commit)}`).", "",
            "Each episode's record is compared field by field; every field but "
            f"{', '.join(f'`{f}`' for f in TIMING_FIELDS)} must be equal (floats bit for bit).",
            "", GRAPH_NOTE, "", f"**{equal} of {total} episodes equal.**"]
    args.out.write_text("\n".join(head + lines) + "\n")
    print(f"{equal} of {total} episodes equal -> {args.out}")
    return 0 if equal == total else 1


if __name__ == "__main__":
    sys.exit(main())
