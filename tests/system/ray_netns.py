"""Ray inside network namespaces the tests create (docs/architecture.md, "Environment facts": Ray
binds to
the network interface's address, so every test that starts Ray runs it in its own namespace).

* :func:`netns` — one namespace with only loopback up: ``ray.init()`` there uses 127.0.0.1.
  Run a driver inside it with :meth:`Netns.python` (``ip netns exec NS python ...``).
* :func:`ray_cluster` — a two-node Ray cluster: namespaces A and B joined by a veth pair
  (10.X.Y.1/24 and 10.X.Y.2/24, X.Y from the test run's pid), ``ray start --head`` in A and
  ``ray start --address`` in B (one CPU each, 100 MB object stores, own temp dirs), up once
  ``ray.nodes()`` in A sees both. The driver runs in A (:attr:`RayCluster.head`).

Every process in the namespaces gets the test process's venv and PYTHONPATH (this copy of
adnode_ros and tests/system first, so workers import both) and ``RAY_USAGE_STATS_ENABLED=0``.
Teardown, whatever happened: SIGTERM to each ``ray start --block``, then SIGKILL to whatever
still runs in the namespaces (``ip netns pids``: only processes these tests started; no
``ray stop``, which kills every Ray process on the machine by name), namespaces and temp dirs
removed. :func:`require` skips the test (with the reason) without root, ``ip`` or Ray.
"""

from __future__ import annotations

import itertools
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import pytest
from adnode_ros.cluster import ray_missing
from ros_testing import wait_for_log

HERE = Path(__file__).resolve().parent
#: The venv's ``ray`` command (next to the test's Python).
RAY = Path(sys.executable).with_name("ray")
#: The head's GCS port (any port is free in a namespace of our own).
HEAD_PORT = 6379
#: Wall seconds for a node to come up on a loaded 2-core machine.
UP_TIMEOUT_S = 120.0
#: Wall seconds each ``ray start --block`` gets to stop its node after SIGTERM.
STOP_GRACE_S = 5.0
_serial = itertools.count()


def skip_reason() -> str | None:
    """Why Ray-in-a-namespace tests cannot run here, or None."""
    if os.geteuid() != 0:
        return "network namespaces need root (ip netns add); CI runs as root"
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2; scripts/setup.sh installs it as root)"
    missing = ray_missing()
    if missing:
        return missing
    if not RAY.exists():
        return f"no `ray` command at {RAY}"
    return None


def require() -> None:
    """pytest.skip with the reason when Ray cannot run in a namespace here."""
    reason = skip_reason()
    if reason:
        pytest.skip(reason)


def _tag() -> int:
    """A number unique to this test run and call (pid × 10 + a counter)."""
    return (os.getpid() % 100000) * 10 + next(_serial) % 10


def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=False)


def ray_env(temp: Path) -> dict[str, str]:
    """The environment of every process in the namespaces (see the module docstring), Ray's
    temp dir under ``temp`` (``RAY_TMPDIR``; short: Ray's socket paths have a length limit)."""
    import adnode_ros

    source = str(Path(adnode_ros.__file__).resolve().parents[1])
    paths = [source, str(HERE), *os.environ.get("PYTHONPATH", "").split(os.pathsep)]
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(p for p in paths if p))
    env["PATH"] = os.pathsep.join([str(RAY.parent), env.get("PATH", "")])
    env["RAY_USAGE_STATS_ENABLED"] = "0"
    env["RAY_TMPDIR"] = str(temp)
    return env


@dataclass(frozen=True)
class Netns:
    """A network namespace this test made, and the temp dir of the Ray processes in it."""

    name: str
    temp: Path

    def command(self, *args: str | Path) -> list[str]:
        return ["ip", "netns", "exec", self.name, *map(str, args)]

    def python(self, *args: str | Path, timeout: float = 300.0) -> subprocess.CompletedProcess:
        """The test's Python with ``args`` inside the namespace (output captured)."""
        return subprocess.run(self.command(sys.executable, *args), env=ray_env(self.temp),
                              capture_output=True, text=True, timeout=timeout, check=False)

    def popen(self, args: list[str | Path], log: Path) -> subprocess.Popen:
        """``args`` in the background inside the namespace (own process group), output to
        ``log``."""
        with open(log, "w") as out:
            return subprocess.Popen(self.command(*args), stdout=out, stderr=subprocess.STDOUT,
                                    env=ray_env(self.temp), start_new_session=True)

    def kill_all(self) -> None:
        """SIGKILL every process still inside the namespace (each by its pid)."""
        for pid in _ip("netns", "pids", self.name).stdout.split():
            try:
                os.kill(int(pid), signal.SIGKILL)
            except ProcessLookupError:
                pass


def _remove(spaces: list[Netns]) -> None:
    for ns in spaces:
        ns.kill_all()
    deadline = time.monotonic() + 10.0
    while any(_ip("netns", "pids", ns.name).stdout.strip() for ns in spaces) \
            and time.monotonic() < deadline:
        time.sleep(0.1)
    for ns in spaces:
        _ip("netns", "del", ns.name)
        shutil.rmtree(ns.temp, ignore_errors=True)
    listed = _ip("netns", "list").stdout.split()
    assert not any(ns.name in listed for ns in spaces), listed


def _add(ns: Netns, made: list[Netns]) -> None:
    """``ns`` created (and listed in ``made``, for the teardown) with loopback up."""
    done = _ip("netns", "add", ns.name)
    if done.returncode != 0:
        pytest.skip(f"ip netns add failed: {done.stderr.strip()}")
    made.append(ns)
    ns.temp.mkdir(parents=True, exist_ok=True)
    up = _ip("-n", ns.name, "link", "set", "lo", "up")
    assert up.returncode == 0, up.stderr


@contextmanager
def netns() -> Iterator[Netns]:
    """One fresh namespace with loopback up (and nothing else), removed afterwards."""
    require()
    tag = _tag()
    ns = Netns(f"adray{tag}", Path(f"/tmp/ray{tag}"))
    made: list[Netns] = []
    try:
        _add(ns, made)
        yield ns
    finally:
        _remove(made)


@dataclass(frozen=True)
class RayCluster:
    """A running two-node cluster: ``address`` (HOST:PORT of the head, in ``head``'s
    namespace, where the driver runs), the worker node's namespace and both node addresses."""

    address: str
    head: Netns
    worker: Netns
    head_ip: str
    worker_ip: str


def _log_tail(path: Path, lines: int = 20) -> str:
    return "\n".join(path.read_text(errors="replace").splitlines()[-lines:]) \
        if path.exists() else ""


def _wait_started(proc: subprocess.Popen, log: Path, what: str) -> None:
    """Until ``ray start --block`` says the node runs (or it exited: a failure)."""
    exited = lambda: "" if proc.poll() is None else \
        f"{what} exited {proc.returncode}:\n{_log_tail(log)}"   # noqa: E731
    assert wait_for_log(log, "Ray runtime started", UP_TIMEOUT_S, exited, poll_s=0.2), \
        f"{what} not up in {UP_TIMEOUT_S} s:\n{_log_tail(log)}"


@contextmanager
def ray_cluster(log_dir: Path) -> Iterator[RayCluster]:
    """A two-node Ray cluster in two namespaces joined by a veth pair (module docstring);
    ``ray start`` logs go to ``log_dir``. Torn down afterwards whatever happens."""
    require()
    tag = _tag()
    subnet = f"10.{64 + tag // 254 % 128}.{1 + tag % 254}"
    head = Netns(f"adray{tag}h", Path(f"/tmp/ray{tag}h"))
    worker = Netns(f"adray{tag}w", Path(f"/tmp/ray{tag}w"))
    head_if, worker_if = f"ryh{tag}", f"ryw{tag}"
    head_ip, worker_ip = f"{subnet}.1", f"{subnet}.2"
    log_dir.mkdir(parents=True, exist_ok=True)
    made: list[Netns] = []
    procs: list[subprocess.Popen] = []
    try:
        _add(head, made)
        _add(worker, made)
        for step in [("link", "add", head_if, "type", "veth", "peer", "name", worker_if),
                     ("link", "set", head_if, "netns", head.name),
                     ("link", "set", worker_if, "netns", worker.name),
                     ("-n", head.name, "addr", "add", f"{head_ip}/24", "dev", head_if),
                     ("-n", worker.name, "addr", "add", f"{worker_ip}/24", "dev", worker_if),
                     ("-n", head.name, "link", "set", head_if, "up"),
                     ("-n", worker.name, "link", "set", worker_if, "up")]:
            done = _ip(*step)
            assert done.returncode == 0, f"ip {' '.join(step)}: {done.stderr.strip()}"
        common = ["--block", "--num-cpus", "1", "--object-store-memory", "100000000",
                  "--disable-usage-stats"]
        address = f"{head_ip}:{HEAD_PORT}"
        log = log_dir / "ray_head.log"
        procs.append(head.popen(
            [RAY, "start", "--head", "--node-ip-address", head_ip, "--port", str(HEAD_PORT),
             "--include-dashboard=false", "--temp-dir", head.temp, *common], log))
        _wait_started(procs[-1], log, "ray start --head")
        log = log_dir / "ray_worker.log"
        procs.append(worker.popen(
            [RAY, "start", "--address", address, "--node-ip-address", worker_ip,
             "--temp-dir", worker.temp, *common], log))
        _wait_started(procs[-1], log, "ray start --address")
        up = head.python("-m", "ray_tasks_fixture", "wait_nodes", address, "2",
                         str(UP_TIMEOUT_S), timeout=UP_TIMEOUT_S + 60)
        assert up.returncode == 0, f"{up.stdout}\n{up.stderr[-3000:]}\n" \
            f"{_log_tail(log_dir / 'ray_worker.log')}"
        yield RayCluster(address, head, worker, head_ip, worker_ip)
    finally:
        for proc in reversed(procs):
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
        deadline = time.monotonic() + STOP_GRACE_S
        while any(p.poll() is None for p in procs) and time.monotonic() < deadline:
            time.sleep(0.1)
        _remove(made)   # SIGKILL to what is left
        _ip("link", "del", head_if)   # only if it never moved into a namespace
