"""``adnode bench graph`` end to end with a tiny run (20 control steps of the diff-drive
profile, N 32): the pre-rendered bag replays through the four pipeline processes and the probe,
and the tables come out. No time is asserted (benchmarks/README.md records real runs)."""

from __future__ import annotations

import json
import re

from adnode_ros import cli

STEPS = 20


def test_bench_graph_runs_the_pipeline_and_prints_its_tables(tmp_path, capsys):
    argv = ["bench", "graph", "--steps", str(STEPS), "--profiles", "diffdrive", "--samples",
            "32", "--work", str(tmp_path), "--timeout", "300"]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    assert "Frame → /robot/planned_path" in out and "Per node" in out
    row = next(line for line in out.splitlines() if line.startswith("| diffdrive | 50 "))
    got, control = map(int, re.search(r"\| (\d+) / (\d+) +\|", row).groups())
    assert control == STEPS + 1  # every control frame of the bag was published
    assert 1 <= got <= control  # the pipeline planned from replayed frames
    for node in ("camera_blob_tracker", "state_estimator", "latent_inference", "mppi_planner"):
        assert f"| diffdrive | {node} " in out
    record = json.loads((tmp_path / "probe_diffdrive.json").read_text())
    assert len(record["frames"]) == 2 * STEPS + 1  # 50 fps, 25 Hz: two frames a step
    assert (tmp_path / f"frames_diffdrive_{STEPS}_seed0" / "metadata.yaml").is_file()
