"""nodes/node_container.py: several nodes in one process, each with its own arguments."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest
from adnode_ros.graph import config_dir
from adnode_ros.nodes.node_container import COMPOSABLE, parse_arguments
from diagnostic_msgs.msg import DiagnosticArray

CONTAINER = [sys.executable, "-m", "adnode_ros.nodes.node_container"]


def test_each_node_gets_the_arguments_after_it():
    argv = ["camera_blob_tracker", "--ros-args", "-p", "a:=1", "--", "state_estimator",
            "mppi_planner", "--ros-args", "--params-file", "f.yaml", "--"]
    assert parse_arguments(argv)[1] == [
        ("camera_blob_tracker", ["--ros-args", "-p", "a:=1"]), ("state_estimator", []),
        ("mppi_planner", ["--ros-args", "--params-file", "f.yaml"])]


@pytest.mark.parametrize(("argv", "executor", "nodes"), [
    (["state_estimator"], "events", [("state_estimator", [])]),
    (["--executor", "single", "state_estimator"], "single", [("state_estimator", [])]),
    (["state_estimator", "--executor=single"], "single", [("state_estimator", [])]),
    (["state_estimator", "--ros-args", "-p", "a:=1", "--", "--executor", "single",
      "mppi_planner"], "single",
     [("state_estimator", ["--ros-args", "-p", "a:=1"]), ("mppi_planner", [])]),
    # inside a node's --ros-args block it is that node's argument, not the container's
    (["state_estimator", "--ros-args", "--executor", "single", "--"], "events",
     [("state_estimator", ["--ros-args", "--executor", "single"])]),
])
def test_executor_is_read_anywhere_outside_a_ros_args_block(argv, executor, nodes):
    assert parse_arguments(argv) == (executor, nodes)


@pytest.mark.parametrize(("argv", "named"), [
    (["--executor", "multi", "state_estimator"], "--executor takes one of events, single, "
                                                 "got 'multi'"),
    (["state_estimator", "--executor"], "got ''"),
    (["--executor", "single", "state_estimator", "--executor=events"], "given twice"),
])
def test_a_bad_executor_is_named(argv, named):
    with pytest.raises(ValueError, match=named):
        parse_arguments(argv)
    run = subprocess.run(CONTAINER + argv, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and named in run.stderr, run.stderr


@pytest.mark.parametrize(("argv", "named"), [
    (["camera_blob_tracker", "bag_recorder"], "unknown node 'bag_recorder'"),
    (["state_estimator", "state_estimator"], "state_estimator given twice"),
    (["--ros-args", "-p", "a:=1", "--", "state_estimator"], "--ros-args before any node"),
    ([], "no node given"),
])
def test_a_bad_composition_is_named(argv, named):
    with pytest.raises(ValueError, match=named):
        parse_arguments(argv)
    run = subprocess.run(CONTAINER + argv, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and f"error: node_container: {named}" in run.stderr, run.stderr
    if "unknown" in named or "no node" in named:
        assert ", ".join(COMPOSABLE) in run.stderr


def test_two_nodes_run_in_one_process_each_with_its_own_parameters(ros):
    # the estimator's fps is its own: given to the tracker too it would be an unknown parameter
    proc = subprocess.Popen(CONTAINER + [
        "camera_blob_tracker", "--ros-args", "--params-file",
        str(config_dir() / "camera_blob_tracker.yaml"), "--",
        "state_estimator", "--ros-args", "--params-file",
        str(config_dir() / "state_estimator.yaml"), "-p", "fps:=60.0", "-p",
        "control_dt_s:=0.0666", "--"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True, start_new_session=True)
    try:
        probe = ros.probe("container_probe", listen={"/diagnostics": DiagnosticArray})
        assert ros.spin_until(lambda: probe.status("camera_blob_tracker")
                              and probe.status("state_estimator"), timeout=60.0), \
            proc.poll()
        assert {"camera_blob_tracker", "state_estimator"} <= set(probe.get_node_names())
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out


def test_an_unknown_parameter_of_one_node_is_named_and_exits_2():
    run = subprocess.run(CONTAINER + [
        "camera_blob_tracker", "--", "state_estimator", "--ros-args", "-p",
        "no_such_setting:=1", "--"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2, run.stderr
    assert "no_such_setting" in run.stderr and "state_estimator" in run.stderr, run.stderr
