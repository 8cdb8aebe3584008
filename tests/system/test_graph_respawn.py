"""``adnode graph`` with launch semantics (issue 15): ``kill -9`` of one node.

* ``--respawn``, lock-step, the pipeline in its node container (the default): the graph reports
  the container's exit and restarts it; while it is gone the bridge waits (re-publishing; no
  step is applied), and the restarted planner resumes planning. Every /cmd_applied stamp is
  unique and spaced by dt.
* ``--respawn``, realtime, ``--separate``: while the planner is gone the bridge applies the safe
  command (zero) after its command timeout; the restarted planner plans again; stamps unique,
  spaced by dt.
* without ``--respawn``: the exit is reported (name, signal, log lines) and every other node
  keeps running until Ctrl-C; with ``--exit-on-node-exit`` the graph stops itself instead.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from adnode_ros.dynamics import CheckpointError, load_model
from ros_testing import CommandProbe, wait_for_log

REPO = Path(__file__).resolve().parents[2]
MODEL = REPO / "models/diffdrive/adnode_p2"
STEP_NS = 40_000_000
LOCKSTEP_WAIT_S = 0.25
COMMAND_TIMEOUT_S = 0.5
STEPS_BETWEEN = 15
RESPAWN_DELAY_S = 1.0
#: Wall seconds a (re)started graph or planner may take to load and plan on a loaded machine.
START_TIMEOUT_S = 180.0
RESTART_TIMEOUT_S = 120.0
PID = r"{node} \(pid (\d+)"


def start_probe(domain: int) -> CommandProbe:
    """The test's probe in its own ROS context on ``domain`` (:func:`stop_probe` ends both)."""
    rclpy.init(domain_id=domain)
    return CommandProbe("respawn_probe")


def stop_probe(probe: CommandProbe) -> None:
    probe.close()
    rclpy.try_shutdown()


class Graph:
    """``adnode graph ...`` as a process, its output in a file."""

    def __init__(self, args: list[str], tmp_path: Path, domain: int) -> None:
        self.out = tmp_path / "graph.out"
        with self.out.open("w") as stdout:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "adnode_ros.cli", "graph", *args,
                 "--log-dir", str(tmp_path / "logs")],
                stdout=stdout, stderr=subprocess.STDOUT,
                env={**os.environ, "ROS_DOMAIN_ID": str(domain)},
                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))

    def text(self) -> str:
        return self.out.read_text(errors="replace")

    def pid(self, node: str, after: str = "started") -> int:
        """The pid of ``node`` in the line starting with ``graph ...: <after>``."""
        lines = [line for line in self.text().splitlines() if f": {after}" in line]
        return int(re.search(PID.format(node=node), lines[-1]).group(1))

    def wait_for_text(self, pattern: str, probe: CommandProbe | None, timeout: float) -> bool:
        """Until the graph's output matches ``pattern``, the probe spinning meanwhile."""
        return wait_for_log(self.out, pattern, timeout, poll_s=0.1, regex=True,
                            between=probe.spin_for if probe is not None else None)

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(90)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()


def params_file(tmp_path: Path, node: str, params: dict) -> str:
    path = tmp_path / f"{node}.yaml"
    path.write_text(yaml.safe_dump({node: {"ros__parameters": params}}))
    return f"{node}={path}"


def kill(pid: int) -> float:
    os.killpg(pid, signal.SIGKILL)
    return time.monotonic()


#: (bridge and planner mode, how the graph runs the pipeline): killed is the process holding
#: the planner, the node container (the graphs' default: the pipeline's four nodes) or, with
#: ``--separate``, mppi_planner's own.
LAYOUTS = [("lockstep", "composed"), ("realtime", "separate")]


@pytest.mark.parametrize(("mode", "layout"), LAYOUTS)
def test_respawned_planner_resumes_and_every_step_is_applied_once(tmp_path, domain, mode,
                                                                  layout):
    try:
        load_model(MODEL, robot="diffdrive")
    except CheckpointError as exc:
        pytest.skip(f"the shipped checkpoint does not load with this code: {exc}")
    bridge = {"camera_width": 320, "camera_height": 240, "lockstep_wait_s": LOCKSTEP_WAIT_S,
              "command_timeout_s": COMMAND_TIMEOUT_S, "mode": mode,
              "initial_state": [0.8, 0.4, 3.0, 0.0, 0.0, 0.0]}
    planner = {"model_path": str(MODEL), "lockstep_wait_s": LOCKSTEP_WAIT_S, "mode": mode,
               "num_samples": 128, "publish_planned_path": False}
    probe = start_probe(domain)
    holder = "node_container" if layout == "composed" else "mppi_planner"
    graph = Graph(["sim_diffdrive", "--respawn", "--respawn-delay", str(RESPAWN_DELAY_S),
                   *(["--separate"] if layout == "separate" else []),
                   "--node-params", params_file(tmp_path, "sim_bridge", bridge),
                   "--node-params", params_file(tmp_path, "mppi_planner", planner),
                   "--node-params", params_file(tmp_path, "latent_inference",
                                                {"model_path": str(MODEL)})],
                  tmp_path, domain)
    try:
        assert probe.spin_until(lambda: probe.planned_after(0.0)
                                and len(probe.applied) >= STEPS_BETWEEN, START_TIMEOUT_S), \
            graph.text()
        killed = kill(graph.pid(holder))
        assert graph.wait_for_text(rf"{holder} \(pid \d+\) was killed by SIGKILL", probe,
                                   10.0), graph.text()
        assert graph.wait_for_text(rf"respawned {holder} \(pid \d+, restart 1\)", probe,
                                   10.0 + RESPAWN_DELAY_S), graph.text()
        respawned = time.monotonic()
        assert probe.spin_until(lambda: probe.planned_after(respawned)
                                and probe.steps_after(respawned) >= STEPS_BETWEEN,
                                RESTART_TIMEOUT_S), graph.text()
        planned_again = next(at for at, src in probe.sources if at > respawned and src == "plan")
        dead = [(at, a) for at, _, a in probe.applied if killed + 0.2 < at < respawned]
        if mode == "lockstep":   # the bridge waits (re-publishing) for the planner
            assert not dead, dead
            assert any(killed + 0.2 < at < respawned for at in probe.clock)
        else:   # after its command timeout the bridge applies the safe command until the
            # respawned planner is back: the steps up to the respawn end in a run of safe ones
            before = [a for at, _, a in probe.applied if killed < at < respawned]
            safe_tail = 0
            for action in reversed(before):
                if action != (0.0, 0.0):
                    break
                safe_tail += 1
            assert safe_tail >= 2, before
        others = "sim_bridge" if layout == "composed" else \
            "sim_bridge|camera_blob_tracker|state_estimator|latent_inference"
        assert not re.search(rf"({others}) \(pid \d+\) (exited|was killed)", graph.text())
    finally:
        rc = graph.stop()
        stop_probe(probe)
    text = graph.text()
    assert rc == 1, text   # a node exited during the run
    assert "graph sim_diffdrive: stopped" in text and f"{holder} 0" in text, text
    stamps = [s for _, s, _ in probe.applied]
    assert len(set(stamps)) == len(stamps)
    assert np.all(np.diff(stamps) == STEP_NS), np.unique(np.diff(stamps))
    print(f"\n{mode}: {len(stamps)} steps applied once each, 40 ms apart; planning again "
          f"{planned_again - respawned:.1f} s after the respawn")


def test_without_respawn_the_others_keep_running_and_the_exit_is_reported(tmp_path, domain):
    bridge = params_file(tmp_path, "sim_bridge", {"camera_width": 320, "camera_height": 240,
                                                  "lockstep_wait_s": LOCKSTEP_WAIT_S})
    (tmp_path / "run").mkdir()
    probe = start_probe(domain)
    graph = Graph(["sim_diffdrive", "--driver", "random", "--node-params", bridge],
                  tmp_path / "run", domain)
    try:
        assert probe.spin_until(lambda: len(probe.applied) >= STEPS_BETWEEN, START_TIMEOUT_S), \
            graph.text()
        names = ("sim_bridge", "node_container")   # the tracker and estimator in it
        pids = {n: graph.pid(n) for n in names}
        killed = kill(graph.pid("random_driver"))
        assert graph.wait_for_text(r"random_driver \(pid \d+\) was killed by SIGKILL; log "
                                   r"\S+random_driver\.log:\n    ", probe, 10.0), graph.text()
        probe.spin_for(3.0)
        for name, pid in pids.items():   # still running
            os.kill(pid, 0)
        assert graph.proc.poll() is None
        # the lock-step bridge waits, re-publishing its last state, and applies nothing (on a
        # loaded machine a re-publish to the killed reader's topics can take a while: wait for
        # the third one rather than a fixed time)
        republished = lambda: sum(at > killed + 1.0 for at in probe.clock)   # noqa: E731
        probe.spin_until(lambda: republished() >= 3, 15.0)
        assert republished() >= 3
        assert probe.steps_after(killed + 0.2) == 0
    finally:
        rc = graph.stop()
        stop_probe(probe)
    text = graph.text()
    assert rc == 1, text
    stopped = re.search(r"stopped (.*) \(exit codes", text).group(1)
    assert all(f"{n} 0" in stopped for n in names) and "random_driver -9" in stopped, text

    # --exit-on-node-exit: today's behaviour, the graph stops itself
    (tmp_path / "exit").mkdir()
    graph = Graph(["sim_diffdrive", "--driver", "random", "--exit-on-node-exit",
                   "--node-params", bridge], tmp_path / "exit", domain)
    try:
        assert graph.wait_for_text(r"started .*random_driver \(pid \d+\)", None, 30.0)
        # killed once it runs (its log says it is up)
        log = tmp_path / "exit/logs/random_driver.log"
        assert wait_for_log(log, "actions held", START_TIMEOUT_S, poll_s=0.1), graph.text()
        kill(graph.pid("random_driver"))
        assert graph.proc.wait(60) == 1
    finally:
        graph.stop()
    assert "stopping: a node exited (--exit-on-node-exit)" in graph.text(), graph.text()
