"""``adnode bench graph --view`` end to end with a tiny run (20 control steps of the diff-drive
profile, N 32, one pair): the profile runs without, then with the live view (the rollout
markers on, a Foxglove protocol client connected), and the report gives the pair's with /
without ratios and what the client received. No time is asserted (benchmarks/README.md records
real runs)."""

from __future__ import annotations

import json
import re

from adnode_ros import cli

STEPS = 20


def test_bench_graph_view_runs_a_pair_and_reports_its_ratios(tmp_path, capsys):
    argv = ["bench", "graph", "--steps", str(STEPS), "--profiles", "diffdrive", "--samples",
            "32", "--work", str(tmp_path), "--timeout", "300", "--view", "1"]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    for name in ("diffdrive pair 1", "diffdrive pair 1 view"):
        row = next(line for line in out.splitlines() if re.match(rf"\| {name} +\| 50 ", line))
        got, control = map(int, re.search(r"\| (\d+) / (\d+) +\|", row).groups())
        assert control == STEPS + 1 and 1 <= got <= control, row
    assert re.search(r"\| diffdrive pair 1 view +\| live_view ", out), out
    ratio = next(line for line in out.splitlines() if re.match(r"\| diffdrive +\| 1 +\|", line))
    p50, p99 = map(float, ratio.split("|")[5].split("/"))
    assert p50 > 0 and p99 > 0
    assert re.search(r"\| diffdrive +\| median +\|", out)
    viewed = json.loads((tmp_path / "probe_diffdrive_pair_1_view.json").read_text())
    received = viewed["view_messages"]
    # the view takes the newest message of each topic 10 times a second (a 0.8 s run)
    assert received.get("/mppi/rollouts", 0) >= 1 and received.get("/robot/pose", 0) >= 2
    plain = json.loads((tmp_path / "probe_diffdrive_pair_1.json").read_text())
    assert "view_messages" not in plain and "live_view" not in plain["cpu_share"]
