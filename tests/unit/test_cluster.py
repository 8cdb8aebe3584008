"""adnode_ros.cluster without starting Ray: Ray is imported only when tasks run, a missing
Ray and every bad argument are clear errors at the call, an unreachable head is an error in
seconds (tests/system/test_cluster_ray.py runs real tasks, inside network namespaces)."""

from __future__ import annotations

import socket
import subprocess
import sys
import time

import pytest
from adnode_ros.cluster import TaskFailed, map_unordered, ray_missing

from adnode_ros import cluster


def square(x: int) -> int:
    return x * x


@pytest.fixture()
def no_ray(monkeypatch):
    """Ray as if not installed (``import ray`` fails, find_spec finds nothing)."""
    monkeypatch.setitem(sys.modules, "ray", None)


def test_importing_the_module_imports_no_ray():
    code = "import sys, adnode_ros.cluster; print('ray' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    assert done.stdout.strip() == "False"


def test_ray_missing_says_how_to_install(no_ray):
    assert "ray==2.61.0" in ray_missing()
    with pytest.raises(RuntimeError, match="Ray is not installed"):
        map_unordered(square, [1, 2])


def test_no_items_need_no_ray(no_ray):
    assert list(map_unordered(square, [])) == []


def test_ray_missing_is_none_when_installed():
    pytest.importorskip("ray")
    assert ray_missing() is None


def test_task_failed_is_a_runtime_error():
    assert issubclass(TaskFailed, RuntimeError)


@pytest.mark.parametrize("fn, match", [
    (lambda x: x, "module-level function"),
    (None, "fn must be a function"),
    ("square", "fn must be a function"),
])
def test_fn_must_be_a_module_level_function(fn, match):
    with pytest.raises(ValueError, match=match):
        map_unordered(fn, [1])


def test_a_nested_function_is_refused():
    def nested(x):
        return x

    with pytest.raises(ValueError, match="module-level.*nested"):
        map_unordered(nested, [1])


@pytest.mark.parametrize("kwargs, match", [
    ({"max_retries": -1}, "max_retries must be an int >= 0"),
    ({"max_retries": 1.5}, "max_retries"),
    ({"max_retries": True}, "max_retries"),
    ({"num_cpus": 0}, "num_cpus must be a number > 0"),
    ({"num_cpus": -1.0}, "num_cpus"),
    ({"num_cpus": "1"}, "num_cpus"),
    ({"num_cpus": float("nan")}, "num_cpus"),
    ({"address": ""}, "expected HOST:PORT"),
    ({"address": "10.0.0.1"}, "expected HOST:PORT"),
    ({"address": "10.0.0.1:99999"}, "expected HOST:PORT"),
    ({"address": ":6379"}, "expected HOST:PORT"),
    ({"address": 6379}, "expected HOST:PORT"),
])
def test_bad_arguments_are_clear_errors_at_the_call(kwargs, match, no_ray):
    # raised before Ray is needed: with Ray "missing" the argument error still comes first
    with pytest.raises(ValueError, match=match):
        map_unordered(square, [1], **kwargs)


def test_good_addresses_pass_the_check():
    assert cluster._checked_address(" 10.1.2.3:6379 ") == "10.1.2.3:6379"
    assert cluster._checked_address("auto") == "auto"
    assert cluster._checked_address("head.local:1") == "head.local:1"


def test_an_unreachable_head_is_an_error_within_the_timeout():
    pytest.importorskip("ray")
    with socket.socket() as s:   # a loopback port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    start = time.monotonic()
    tasks = map_unordered(square, [1], address=f"127.0.0.1:{port}")
    with pytest.raises(RuntimeError, match=f"cannot reach the Ray head at 127.0.0.1:{port}"):
        next(tasks)
    assert time.monotonic() - start < cluster.CONNECT_TIMEOUT_S + 5
    import ray

    assert not ray.is_initialized()


def test_item_text_is_short():
    assert cluster._item_text([1, 2]) == "[1, 2]"
    long = cluster._item_text("x" * 1000)
    assert len(long) == cluster.ITEM_REPR_CHARS and long.endswith("...")
