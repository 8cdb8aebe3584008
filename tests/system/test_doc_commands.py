"""The commands in README.md and docs/*.md stay true: every fenced shell command is either run
here (those that take under a minute, from the repository root, as a newcomer would) or listed
with the reason it is not. A command in neither list fails the test, so a new command in the
docs has to be sorted into one."""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
from pathlib import Path

import pytest
from ros_testing import wait_for_log

REPO = Path(__file__).resolve().parents[2]
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
#: Fenced blocks whose language is one of these hold no shell commands (``floors``: the
#: layering test's floors in docs/architecture.md).
NOT_SHELL = {"yaml", "json", "python", "text", "floors"}
#: Commands run here (by prefix): to their end, and exit 0 ...
RUN = (
    ".venv/bin/adnode sim ",
    ".venv/bin/sim_bridge ",
    ".venv/bin/bag_player ",
)
#: ... except a node that runs until Ctrl-C: once its log says it is up (the line here), it gets
#: SIGINT and must exit 0.
UNTIL_CTRL_C = {".venv/bin/sim_bridge ": "mode, command on"}
RUN_TIMEOUT_S = 60
#: Commands not run here (by prefix), and why.
SKIP = {
    "bash scripts/setup.sh": "the README's first command: CI (.ci/run) runs it on a fresh clone",
    ".venv/bin/python -m pytest": "the README's second command: this is it",
    "timeout -s INT 60 .venv/bin/adnode graph sim_diffdrive --driver random": "records for 60 s "
    "and trains on it: tests/system/test_graph_record_train.py runs the same loop",
    ".venv/bin/adnode train": "training takes minutes or more (tests/system/test_cli_pipeline.py "
    "trains a quick profile)",
    ".venv/bin/adnode collect diffdrive --out bags/train": "thousands of trajectories (minutes); "
    "tests/system/test_cli_pipeline.py collects a small bag",
    ".venv/bin/adnode collect diffdrive --out bags/train/diffdrive_camera_test": "renders the "
    "camera for 64 trajectories (minutes)",
    ".venv/bin/adnode collect sphero": "renders the camera for 12 episodes (minutes); "
    "tests/system/test_sphero_learning.py collects a small set",
    ".venv/bin/adnode bag info bags/train/": "needs the 2048-trajectory collection above",
    ".venv/bin/adnode eval model": "needs the collected test bags or a real robot's",
    ".venv/bin/adnode eval table1": "a table takes minutes (--quick too: seven models)",
    ".venv/bin/adnode eval table2 --resume --threads 1 --ray": "needs your Ray cluster: "
    "tests/system/test_cluster_ray.py runs a quick table through one in network namespaces",
    ".venv/bin/adnode eval batch-check": "reads the checked-in raw records "
    "(tests/unit/test_eval_batch_check.py checks it on records of its own)",
    ".venv/bin/adnode bench eval": "runs for many minutes; tests/unit/test_bench_smoke.py runs "
    "it with tiny sizes",
    ".venv/bin/adnode eval run --scenario my_floor.yaml": "my_floor.yaml is the user's own file",
    ".venv/bin/adnode eval report": "rewrites the checked-in RESULTS.md",
    ".venv/bin/adnode eval sphero": "episodes through the ROS graph (minutes); "
    "tests/system/test_eval_sphero.py runs one",
    "scripts/run_diffdrive_tables.sh": "Tables 1, 2 and 5 afresh (hours)",
    "scripts/train_models.sh": "trains the shipped models (minutes to hours)",
    "timeout -s INT 60 .venv/bin/adnode graph sim_sphero": "records for 60 s: "
    "tests/system/test_graph_sim_sphero.py runs the stand-in's graph",
    "set -a; . ./graph_two_hosts.env": "needs your edited copy of the two-host settings",
    ".venv/bin/adnode graph sim_diffdrive --part": "runs until Ctrl-C on two hosts: "
    "tests/system/test_graph_split.py runs both parts",
    ".venv/bin/adnode graph sphero": "needs a Sphero BOLT and a camera",
    ".venv/bin/adnode graph sim_diffdrive --view": "runs until Ctrl-C, served to a viewer: "
    "tests/system/test_live_view.py connects a Foxglove protocol client to it",
    ".venv/bin/ray start": "starts a Ray node on this host's network; "
    "tests/system/test_cluster_ray.py starts a two-node cluster in network namespaces",
    ".venv/bin/adnode calibrate --points my_table_points.yaml": "needs your table's points and "
    "your camera's frame (tests/unit/test_calibration.py calibrates a rendered one)",
}


def doc_commands() -> list[tuple[str, str]]:
    """(file, command) of every shell command in a fenced block of the docs (continuation lines
    joined, comments and blank lines dropped)."""
    out = []
    for doc in DOCS:
        text = doc.read_text()
        for block in re.finditer(r"^```(\w*)\n(.*?)^```", text, re.MULTILINE | re.DOTALL):
            if block.group(1) in NOT_SHELL:
                continue
            for line in re.sub(r"\\\n\s*", " ", block.group(2)).splitlines():
                line = line.strip()
                if line and not line.startswith("#"):
                    out.append((doc.relative_to(REPO).as_posix(), line))
    return out


COMMANDS = doc_commands()


def test_every_doc_command_is_run_or_has_a_reason():
    assert len(COMMANDS) >= 20, COMMANDS   # the parser found the docs' blocks
    unsorted = [(f, c) for f, c in COMMANDS
                if not c.startswith(RUN) and not any(c.startswith(s) for s in SKIP)]
    assert not unsorted, f"commands neither run nor skipped with a reason: {unsorted}"
    unused = [s for s in SKIP if not any(c.startswith(s) for _, c in COMMANDS)]
    assert not unused, f"skip reasons for commands the docs no longer have: {unused}"


@pytest.mark.parametrize("doc,command", [(f, c) for f, c in COMMANDS if c.startswith(RUN)],
                         ids=lambda v: v if v.endswith(".md") else v.split()[0].split("/")[-1])
def test_the_doc_command_runs(doc, command, tmp_path, domain):
    line = command.split("  #")[0].strip()
    if "out/demo/bag" in line and not (REPO / "out/demo/bag/metadata.yaml").is_file():
        pytest.skip("needs the demo's bag (the README's first command records out/demo/bag)")
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_LOG_DIR": str(tmp_path / "ros_log")}
    up = next((text for prefix, text in UNTIL_CTRL_C.items() if line.startswith(prefix)), None)
    log = tmp_path / "out.log"
    with open(log, "w") as out:
        proc = subprocess.Popen(shlex.split(line), cwd=REPO, env=env, stdout=out,
                                stderr=subprocess.STDOUT)
    try:
        if up is not None:
            assert wait_for_log(log, up, RUN_TIMEOUT_S, poll_s=0.2, exited=lambda: "" if proc.poll()
                                is None else f"{line}: exited {proc.returncode} before "
                                f"{up!r}\n{log.read_text()[-3000:]}"), \
                f"{line}: not up in {RUN_TIMEOUT_S} s"
            proc.send_signal(signal.SIGINT)
        code = proc.wait(RUN_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert code == 0, f"{doc}: {line}\nexit {code}\n{log.read_text()[-3000:]}"
