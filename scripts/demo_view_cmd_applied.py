"""The lock-step demo's /cmd_applied without and with the live view, compared bit for bit.

Runs ``adnode demo`` alternately without ``--view`` and with it (a Foxglove protocol client
connected and subscribed to every channel while it runs), ``--pairs`` times, each into its own
folder under ``--out``, and compares the recorded bags' /cmd_applied (stamps and the float64
values of every field) with the first run's, over the commands both recorded: the graph is
stopped on the wall clock once the goal monitor has decided, so a run's bag may hold a step or
two more after the goal; the step the goal was reached at must be the same. The view only
listens, so every run must match;
the lock-step graph's waits are wall time, so on a loaded machine a run can differ for reasons
of its own (the start-up watchdog): run it on a quiet one.

    .venv/bin/python scripts/demo_view_cmd_applied.py --pairs 1
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import time
from pathlib import Path

from adnode_ros.data.bag_io import BagReader
from adnode_ros.viewer.client import FoxgloveClient, free_port


def applied(bag: Path) -> list[tuple]:
    """(stamp ns, linear xyz, angular xyz) of every /cmd_applied message of ``bag``."""
    with BagReader(bag) as reader:
        return [(m.header.stamp.sec, m.header.stamp.nanosec,
                 m.twist.linear.x, m.twist.linear.y, m.twist.linear.z,
                 m.twist.angular.x, m.twist.angular.y, m.twist.angular.z)
                for _, _, m in reader.messages(["/cmd_applied"])]


def reached_step(log: Path) -> int | None:
    """The step ``adnode demo`` says the goal was reached at (None: not reached)."""
    match = re.search(r"reached the goal .* at step (\d+)", log.read_text())
    return int(match.group(1)) if match else None


def run_demo(out: Path, view: bool) -> tuple[list[tuple], dict[str, int]]:
    """One demo run; its /cmd_applied and, with the view, what the client received."""
    cmd = [sys.executable, "-m", "adnode_ros.cli", "demo", "--out", str(out)]
    port = free_port() if view else None
    if view:
        cmd += ["--view", str(port)]
    log = out.with_suffix(".log")
    out.parent.mkdir(parents=True, exist_ok=True)
    with log.open("w") as stdout:
        proc = subprocess.Popen(cmd, stdout=stdout, stderr=subprocess.STDOUT)
        client = FoxgloveClient("127.0.0.1", port, connect_timeout_s=120.0) if view else None
        code = proc.wait(600)
        counts = client.counts() if client else {}
        if client:
            client.close()
    if code != 0:
        raise RuntimeError(f"demo exited {code}; see {log}")
    return applied(out / "bag"), counts


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pairs", type=int, default=1)
    parser.add_argument("--out", default="out/demo_view")
    args = parser.parse_args()
    root = Path(args.out) / time.strftime("%Y%m%dT%H%M%S")
    first, first_step, results = None, None, []
    for k in range(1, args.pairs + 1):
        for view in (False, True):
            name = f"pair{k}_{'view' if view else 'plain'}"
            cmds, counts = run_demo(root / name, view)
            step = reached_step((root / name).with_suffix(".log"))
            if first is None:
                first, first_step = cmds, step
            n = min(len(cmds), len(first))
            same = cmds[:n] == first[:n] and step == first_step and step is not None
            results.append(same)
            extra = f"; the client received {sum(counts.values())} messages on " \
                    f"{len(counts)} channels" if view else ""
            print(f"{name}: goal at step {step}, {len(cmds)} /cmd_applied recorded, the "
                  f"{n} both hold {'identical to' if same else 'DIFFERENT from'} the first "
                  f"run's{extra}", flush=True)
    print(f"{sum(results)} of {len(results)} runs identical (bit for bit) to the first")
    return 0 if all(results) else 1


if __name__ == "__main__":
    sys.exit(main())
