"""Module-level Ray task functions for the cluster tests, and a driver that runs them.

The tests run the driver inside a network namespace (ray_netns.py), where it calls
``adnode_ros.cluster.map_unordered`` and prints what it yielded as one JSON line::

    python -m ray_tasks_fixture run FN ADDRESS ITEMS_JSON    # ADDRESS "local" = ray.init()
    python -m ray_tasks_fixture stop_early                   # see _stop_early
    python -m ray_tasks_fixture wait_nodes ADDRESS N TIMEOUT_S

``run`` prints ``RESULT {"results": [[index, result], ...]}`` or ``RESULT {"error":
"TaskFailed", "message": ..., "index": ..., "cause": ...}``; ``wait_nodes`` exits 0 once the
cluster has N alive nodes.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path

#: The driver's output line starts with this (Ray may print its own lines around it).
RESULT = "RESULT "


def square(x: int) -> int:
    return x * x


def fail_on(item: list) -> int:
    """``item`` = [x, bad]: x², or a ValueError when x == bad."""
    x, bad = item
    if x == bad:
        raise ValueError(f"deliberate failure on {x}")
    return x * x


def where(x: int) -> list:
    """[x, the node id, the worker pid], after 0.5 s (so both nodes get tasks)."""
    import ray

    time.sleep(0.5)
    return [x, ray.get_runtime_context().get_node_id(), os.getpid()]


def die_once(item: list) -> list:
    """``item`` = [x, victim, marker]: the task of x == victim kills its own worker process
    (SIGKILL) the first time, leaving ``marker``; Ray's retry then finds the marker and
    returns. Returns [x, the node id, the worker pid]."""
    import ray

    x, victim, marker = item
    time.sleep(0.3)
    if x == victim and not Path(marker).exists():
        Path(marker).write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    return [x, ray.get_runtime_context().get_node_id(), os.getpid()]


def sleep_for(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


def _stop_early() -> int:
    """With Ray started here: take the first result of three tasks (0 s, 120 s, 120 s), stop
    iterating, and report how long until both CPUs are free again (the two long tasks
    cancelled) and whether Ray is still up (this driver, not map_unordered, started it)."""
    import ray
    from adnode_ros.cluster import map_unordered

    ray.init(address="local", num_cpus=2, log_to_driver=False, include_dashboard=False,
             object_store_memory=100_000_000)
    tasks = map_unordered(sleep_for, [0.0, 120.0, 120.0])
    first = next(tasks)
    while ray.available_resources().get("CPU", 0.0) > 0.0:   # both long tasks running
        time.sleep(0.1)
    start = time.monotonic()
    tasks.close()   # the caller stops iterating
    while ray.available_resources().get("CPU", 0.0) < 2.0 and time.monotonic() - start < 60:
        time.sleep(0.1)
    print(RESULT + json.dumps({"first": first, "freed_s": time.monotonic() - start,
                               "cpus": ray.available_resources().get("CPU", 0.0),
                               "initialized": ray.is_initialized()}), flush=True)
    ray.shutdown()
    return 0


def _run(fn_name: str, address: str, items_json: str) -> int:
    from adnode_ros.cluster import TaskFailed, map_unordered

    fn = globals()[fn_name]
    try:
        results = list(map_unordered(fn, json.loads(items_json),
                                     None if address == "local" else address))
    except TaskFailed as err:
        print(RESULT + json.dumps({"error": "TaskFailed", "message": str(err),
                                   "index": err.index, "cause": repr(err.cause)}), flush=True)
        return 0
    print(RESULT + json.dumps({"results": results}), flush=True)
    return 0


def _wait_nodes(address: str, want: int, timeout_s: float) -> int:
    import ray

    ray.init(address=address, log_to_driver=False)
    deadline = time.monotonic() + timeout_s
    try:
        while True:
            alive = [n for n in ray.nodes() if n["Alive"]]
            if len(alive) >= want:
                print(f"{len(alive)} alive nodes: "
                      f"{sorted(n['NodeManagerAddress'] for n in alive)}", flush=True)
                return 0
            if time.monotonic() > deadline:
                print(f"only {len(alive)} alive nodes after {timeout_s} s", flush=True)
                return 1
            time.sleep(0.5)
    finally:
        ray.shutdown()


if __name__ == "__main__":
    command, *rest = sys.argv[1:]
    if command == "run":
        sys.exit(_run(*rest))
    if command == "stop_early":
        sys.exit(_stop_early())
    if command == "wait_nodes":
        sys.exit(_wait_nodes(rest[0], int(rest[1]), float(rest[2])))
    sys.exit(f"unknown command {command!r}")
