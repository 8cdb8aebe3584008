"""``adnode_ros.cluster.map_unordered`` on real Ray, always inside network namespaces these
tests create (ray_netns.py; DESIGN.md, "Environment facts"): a local ``ray.init()`` in a
loopback-only namespace, and a two-node cluster (``ray start --head`` / ``ray start
--address`` in two namespaces joined by a veth pair). The driver runs inside the namespace
(ray_tasks_fixture.py) and prints what map_unordered yielded. Needs root, ``ip`` and Ray;
skips elsewhere."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest
from ray_netns import Netns, RayCluster, netns, ray_cluster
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


def test_a_python_error_is_not_retried_and_names_the_item(local_ns):
    out = drive(local_ns, "fail_on", "local", [[x, 3] for x in range(6)])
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
