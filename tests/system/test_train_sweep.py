"""``adnode train --seeds`` (a training sweep): serially here, and as Ray tasks on a local
``ray.init()`` inside a network namespace (ray_netns.py; docs/architecture.md, "Environment
facts").
Both write one checkpoint directory per seed (<out>/seed<K>/<kind>), and with one torch
thread CPU training is deterministic: the Ray run's weights equal the serial run's, seed by
seed. A task that fails (a folder that is no bag) is one error line naming the variant."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from ray_netns import netns

REPO = Path(__file__).resolve().parents[2]
BAG = REPO / "bags/msd_sample"
SEEDS = ("0", "1")
#: msd mlp_p1 on the quick profile: a few seconds a variant.
TRAIN = ["train", "msd", "--model", "mlp_p1", "--data", str(BAG), "--profile", "quick",
         "--threads", "1", "--seeds", *SEEDS]
TIMEOUT_S = 400.0


def checkpoints(out: Path) -> dict[str, tuple[dict, dict]]:
    """{seed dir/kind: (state_dict, config without the run's own seconds)}."""
    found = {}
    for weights in sorted(out.glob("seed*/*/model.pt")):
        config = json.loads((weights.parent / "config.json").read_text())
        config["training"].pop("seconds")
        found[str(weights.parent.relative_to(out))] = (
            torch.load(weights, weights_only=True), config)
    return found


def table_rows(stdout: str) -> list[list[str]]:
    return [[c.strip() for c in line.strip("|").split("|")] for line in stdout.splitlines()
            if line.startswith("| ") and not line.startswith("| seed")]


@pytest.fixture(scope="module")
def ns():
    with netns() as space:
        yield space


def test_the_ray_sweep_equals_the_serial_sweep(ns, tmp_path):
    serial = subprocess.run([sys.executable, "-m", "adnode_ros.cli", *TRAIN,
                             "--out", str(tmp_path / "serial")],
                            capture_output=True, text=True, timeout=TIMEOUT_S, check=False)
    assert serial.returncode == 0, serial.stderr[-3000:]
    ray = ns.python("-m", "adnode_ros.cli", *TRAIN, "--ray", "--out", str(tmp_path / "ray"),
                    timeout=TIMEOUT_S)
    assert ray.returncode == 0, ray.stderr[-3000:]
    for done in (serial, ray):   # one table row per finished variant
        assert sorted(r[:2] for r in table_rows(done.stdout)) == \
            [[s, "mlp_p1"] for s in SEEDS], done.stdout
    want = [f"seed{s}/mlp_p1" for s in SEEDS]
    by_serial, by_ray = checkpoints(tmp_path / "serial"), checkpoints(tmp_path / "ray")
    assert sorted(by_serial) == want and sorted(by_ray) == want
    for name in want:
        (w_serial, c_serial), (w_ray, c_ray) = by_serial[name], by_ray[name]
        assert w_serial.keys() == w_ray.keys()
        assert all(torch.equal(w_serial[k], w_ray[k]) for k in w_serial), name
        assert c_serial == c_ray, name
        assert (tmp_path / "ray" / name / "losses.png").is_file()
    # the seeds give different networks
    w0, w1 = by_serial[want[0]][0], by_serial[want[1]][0]
    assert not all(torch.equal(w0[k], w1[k]) for k in w0)


def test_a_failing_task_is_one_error_line_naming_the_variant(ns, tmp_path):
    not_a_bag = tmp_path / "not_a_bag"
    not_a_bag.mkdir()
    args = [a if a != str(BAG) else str(not_a_bag) for a in TRAIN]
    done = ns.python("-m", "adnode_ros.cli", *args, "--ray", "--out", str(tmp_path / "out"),
                     timeout=TIMEOUT_S)
    assert done.returncode == 1, done.stderr[-3000:]
    error = [line for line in done.stderr.splitlines() if line.startswith("adnode train:")]
    assert len(error) == 1, done.stderr[-3000:]
    assert error[0].startswith("adnode train: error: seed ") and "mlp_p1: " in error[0], error
    assert str(not_a_bag) in error[0], error   # train_kinds' own message
    assert not list((tmp_path / "out").glob("seed*/*/model.pt"))
