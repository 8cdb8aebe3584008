"""``adnode_ros.cluster.map_unordered`` and ``adnode eval <table> --ray`` on real Ray, always
inside network namespaces these tests create (ray_netns.py; docs/architecture.md, "Environment
facts"): a
local ``ray.init()`` in a loopback-only namespace, and a two-node cluster (``ray start --head`` /
``ray start
--address`` in two namespaces joined by a veth pair). The driver runs inside the namespace
(ray_tasks_fixture.py) and prints what map_unordered yielded. Needs root, ``ip`` and Ray;
skips elsewhere."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
from ray_netns import Netns, RayCluster, netns, ray_cluster, ray_env
from ray_tasks_fixture import RESULT

#: Wall seconds one driver run may take (Ray start-up on a loaded 2-core machine included).
DRIVER_TIMEOUT_S = 300.0


def drive(ns: Netns, fn: str, address: str, items: list) -> dict:
    """Run ``map_unordered(fn, items, address)`` by the driver inside ``ns``: its JSON."""
    done = ns.python("-m", "ray_tasks_fixture", "run", fn, address, json.dumps(items),
                     timeout=DRIVER_TIMEOUT_S)
    lines = [line for line in done.stdout.splitlines() if line.startswith(RESULT)]
    assert done.returncode == 0 and lines, f"driver exit {done.returncode}\n{done.stdout}\n" \
        f"{done.stderr[-4000:]}"
    return json.loads(lines[-1][len(RESULT):])


@pytest.fixture(scope="module")
def local_ns() -> Netns:
    with netns() as ns:
        yield ns


@pytest.fixture(scope="module")
def cluster(tmp_path_factory) -> RayCluster:
    with ray_cluster(tmp_path_factory.mktemp("ray_cluster")) as running:
        yield running


def test_local_ray_yields_every_item_once(local_ns):
    items = list(range(12))
    out = drive(local_ns, "square", "local", items)
    assert "error" not in out, out
    assert sorted(i for i, _ in out["results"]) == items
    assert all(result == items[i] ** 2 for i, result in out["results"])


def test_a_python_error_is_not_retried_and_names_the_item(cluster):
    out = drive(cluster.head, "fail_on", cluster.address, [[x, 3] for x in range(6)])
    assert out.get("error") == "TaskFailed", out
    message = out["message"]
    assert "item 3 ([3, 3])" in message, message
    assert "ValueError: deliberate failure on 3" in message, message   # the remote traceback
    assert "fail_on" in message
    assert out["index"] == 3 and out["cause"] == "ValueError('deliberate failure on 3')", out


def test_stopping_early_cancels_the_running_tasks_and_keeps_the_callers_ray(local_ns):
    done = local_ns.python("-m", "ray_tasks_fixture", "stop_early", timeout=DRIVER_TIMEOUT_S)
    lines = [line for line in done.stdout.splitlines() if line.startswith(RESULT)]
    assert done.returncode == 0 and lines, f"{done.stdout}\n{done.stderr[-4000:]}"
    out = json.loads(lines[-1][len(RESULT):])
    assert out["first"] == [0, 0.0]
    # the two 120 s tasks were cancelled: both CPUs free long before they would have ended
    assert out["cpus"] == 2.0 and out["freed_s"] < 60, out
    assert out["initialized"], "map_unordered shut down a Ray it did not start"


def test_tasks_run_on_both_nodes_of_the_cluster(cluster):
    items = list(range(8))
    out = drive(cluster.head, "where", cluster.address, items)
    assert "error" not in out, out
    assert sorted(i for i, _ in out["results"]) == items
    assert all(result[0] == items[i] for i, result in out["results"])
    nodes = Counter(result[1] for _, result in out["results"])
    assert len(nodes) == 2, nodes


def test_a_killed_worker_is_retried_and_every_item_comes_once(cluster, tmp_path):
    marker = tmp_path / "killed"
    victim = 5
    items = [[x, victim, str(marker)] for x in range(8)]
    out = drive(cluster.head, "die_once", cluster.address, items)
    assert "error" not in out, out
    assert marker.exists(), "the victim's worker never killed itself"
    indices = [i for i, _ in out["results"]]
    assert sorted(indices) == list(range(8)), indices
    by_index = dict(out["results"])
    assert by_index[victim][0] == victim
    # the retry ran in another worker process than the one that died
    assert by_index[victim][2] != int(Path(marker).read_text())


# -- adnode eval <table> --ray ADDRESS on the two-node cluster ----------------------------
# A --quick Table 1 through the cluster gives the records of the same table run here without
# Ray (same --batch and --block, one thread; every field but the wall time), and a table whose
# Ray worker is killed mid-run still completes with every record exactly once.
REPO = Path(__file__).resolve().parents[2]
KINDS = ("adnode_p2", "fixed_node")
#: Wall seconds a quick table may take through the cluster (Ray start-up included).
TABLE_TIMEOUT_S = 600.0
#: What a Ray worker running one of the table's tasks is called in ``ps``.
TASK_PROCESS = "ray::run_block_task"


def table_command(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "adnode_ros.cli", "eval", "table1", "--quick", "--models",
            str(REPO / "models"), "--out", str(out), "--threads", "1", "--batch", "2",
            "--kinds", *KINDS, *extra]


def records(out: Path) -> dict[tuple, dict]:
    """{(model, scenario, seed): record less wall_s} of a table run; each episode once."""
    found: dict[tuple, dict] = {}
    for kind in KINDS:
        for line in (out / "raw" / "table1" / f"{kind}.jsonl").read_text().splitlines():
            r = json.loads(line)
            key = (r["model"], r["scenario"], r["seed"])
            assert key not in found, f"{key} recorded twice"
            r.pop("wall_s")
            found[key] = r
    return found


@pytest.fixture(scope="module")
def local_records(tmp_path_factory) -> dict[tuple, dict]:
    """The records of the same table run here without Ray (``--block 2``, as the Ray runs)."""
    out = tmp_path_factory.mktemp("local")
    done = subprocess.run(table_command(out, "--block", "2"), capture_output=True, text=True,
                          timeout=TABLE_TIMEOUT_S, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    return records(out)


def test_a_quick_table_through_the_cluster_gives_the_local_records(cluster, local_records,
                                                                   tmp_path):
    out = tmp_path / "ray"
    done = subprocess.run(cluster.head.command(*table_command(out, "--ray", cluster.address,
                                                              "--block", "2")),
                          capture_output=True, text=True, timeout=TABLE_TIMEOUT_S,
                          check=False, env=_env(cluster))
    assert done.returncode == 0, f"{done.stdout[-2000:]}\n{done.stderr[-4000:]}"
    remote = records(out)
    assert len(remote) == 2 * 2 * len(KINDS)   # 2 seeds × goal and path × kinds
    assert remote == local_records


def test_a_killed_worker_mid_table_leaves_no_record_missing_or_twice(cluster, local_records,
                                                                     tmp_path):
    out = tmp_path / "ray_killed"
    log = tmp_path / "driver.log"
    with open(log, "w") as f:
        driver = subprocess.Popen(
            cluster.head.command(*table_command(out, "--ray", cluster.address, "--block",
                                                "2")),
            stdout=f, stderr=subprocess.STDOUT, env=_env(cluster), start_new_session=True)
    killed = None
    try:
        deadline = time.monotonic() + TABLE_TIMEOUT_S
        while driver.poll() is None and time.monotonic() < deadline:
            if killed is None:
                killed = _kill_a_task_worker()
            time.sleep(0.1)
        assert driver.poll() == 0, log.read_text()[-4000:]
    finally:
        if driver.poll() is None:
            os.killpg(driver.pid, signal.SIGKILL)
    assert killed is not None, "no worker process ran a table task to kill"
    remote = records(out)
    assert Counter(k[0] for k in remote) == {k: 4 for k in KINDS}
    assert remote == local_records   # the killed task's episodes too, once each


def _kill_a_task_worker() -> int | None:
    """SIGKILL one Ray worker process that is running a table task; its pid, or None."""
    ps = subprocess.run(["ps", "-eo", "pid=,args="], capture_output=True, text=True,
                        check=False).stdout
    for line in ps.splitlines():
        pid, _, args = line.strip().partition(" ")
        if args.startswith(TASK_PROCESS):
            try:
                os.kill(int(pid), signal.SIGKILL)
            except ProcessLookupError:
                continue
            return int(pid)
    return None


def _env(cluster: RayCluster) -> dict[str, str]:
    return ray_env(cluster.head.temp)
