"""``adnode bench graph --split --separate`` end to end with a tiny run (20 control steps of
the diff-drive profile, N 32): the profile runs on one host (the pipeline in its node
container), split (latent_inference and mppi_planner, in their part's node container, on
config/fastdds_udp_loopback.xml, UDP only) and with one process per node; the report gives the
rows and the split / single and separate / composed ratios. No time is asserted
(benchmarks/README.md records real runs)."""

from __future__ import annotations

import json
import re

from adnode_ros import cli

STEPS = 20


def test_bench_graph_split_reports_the_split_graph_beside_the_single_host_one(tmp_path,
                                                                              capsys):
    argv = ["bench", "graph", "--steps", str(STEPS), "--profiles", "diffdrive", "--samples",
            "32", "--work", str(tmp_path), "--timeout", "300", "--split", "--separate"]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    for name in ("diffdrive", "diffdrive split"):
        row = next(line for line in out.splitlines()
                   if re.match(rf"\| {name} +\| 50 ", line))
        got, control = map(int, re.search(r"\| (\d+) / (\d+) +\|", row).groups())
        assert control == STEPS + 1 and 1 <= got <= control, row
        for node in ("camera_blob_tracker", "latent_inference", "mppi_planner"):
            assert re.search(rf"\| {name} +\| {node} ", out), (name, node)
    lines = out.splitlines()
    header = next(i for i, line in enumerate(lines) if "| split / single p50 " in line)
    ratio = lines[header + 2]   # the header, the rule, the diffdrive row
    assert ratio.startswith("| diffdrive "), ratio
    p50, p99 = map(float, ratio.strip("| ").split("|")[1:])
    assert p50 > 0 and p99 > 0
    # --separate: one process per node beside the default node container
    header = next(i for i, line in enumerate(lines) if "| separate / composed p50 " in line)
    assert lines[header + 2].startswith("| diffdrive "), lines[header + 2]
    separate = json.loads((tmp_path / "probe_diffdrive_separate.json").read_text())
    assert {"camera_blob_tracker", "state_estimator", "latent_inference", "mppi_planner"} <= \
        set(separate["cpu_share"]), separate["cpu_share"]
    records = {tag: json.loads((tmp_path / f"probe_{tag}.json").read_text())
               for tag in ("diffdrive", "diffdrive_split")}
    assert all(len(r["frames"]) == 2 * STEPS + 1 for r in records.values())
    # split: each part's nodes in their part's node container; the planner part's maps no
    # shared memory (UDP to the rest), the camera pipeline's does; on one host every process
    shm = records["diffdrive_split"]["shm_segments"]
    assert shm["node_container_planner"] == 0 and shm["node_container_robot"] > 0, shm
    assert all(n > 0 for n in records["diffdrive"]["shm_segments"].values())
