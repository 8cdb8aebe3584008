"""Re-run the diff-drive goal cells of Tables 1, 2 and 5 on this machine (float32, the
tables' settings: one torch thread, default batch) for AD-NODE (Phase 2) and the fixed NODE,
and compare with the committed records episode by episode: how many end the same, how many
flip success, and the success rates. Writes a markdown table (stdout, or --out FILE) naming
this machine's CPU. ``python scripts/cross_cpu_goal_cells.py --out results/cross_cpu.md``."""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import torch
from adnode_ros.dynamics import load_model
from adnode_ros.eval.batch import BatchRunner
from adnode_ros.eval.scenario import load_scenario, scenario_dir

REPO = Path(__file__).resolve().parents[1]
CELLS = [("table1", "table1_goal_radial"), ("table2", "table2_goal_tv10"),
         ("table5", "table5_goal_piecewise")]
KINDS = ("adnode_p2", "fixed_node")
BATCH = 16


def cpu_name() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def committed(table: str, scenario: str, kind: str) -> dict[int, dict]:
    out = {}
    for line in (REPO / "results/raw" / table / f"{kind}.jsonl").read_text().splitlines():
        r = json.loads(line)
        if r["scenario"] == scenario and r.get("threads") == 1 and r.get("batch") == BATCH \
                and not r.get("quick"):
            out[r["seed"]] = r   # the newest record of a seed wins
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", help="markdown file to write (default: print)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = [f"Machine: {cpu_name()}, torch {torch.__version__}, 1 thread, batch {BATCH}; "
            "committed records from results/raw/ (made on the machine each table names).", "",
            "| cell | model | success here | success committed | same steps and distance | "
            "success flipped |", "|---|---|---|---|---|---|"]
    for table, scenario in CELLS:
        sc = load_scenario(scenario_dir() / f"{scenario}.yaml")
        for kind in KINDS:
            old = committed(table, scenario, kind)
            model = load_model(REPO / "models/diffdrive" / kind, robot="diffdrive")
            started = time.perf_counter()
            new = {r.seed: r.record() for r in BatchRunner(sc, model, BATCH).run(sc.seeds)}
            seeds = sorted(set(new) & set(old))
            same = sum(new[s]["steps"] == old[s]["steps"] and
                       new[s]["final_distance_m"] == old[s]["final_distance_m"] for s in seeds)
            flips = sum(new[s]["success"] != old[s]["success"] for s in seeds)
            rate = lambda recs: 100 * sum(recs[s]["success"] for s in seeds) / len(seeds)  # noqa
            rows.append(f"| {scenario} | {kind} | {rate(new):.0f} % | {rate(old):.0f} % | "
                        f"{same} of {len(seeds)} | {flips} |")
            print(rows[-1], f"({time.perf_counter() - started:.0f} s)", flush=True)
    text = "\n".join(rows) + "\n"
    if args.out:
        Path(args.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
