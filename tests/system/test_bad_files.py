"""Bad files given to the executables: truncated / corrupt / foreign / malicious checkpoints,
truncated / corrupt / foreign bags, params files with unknown or ill-typed parameters, bad YAML,
YAML with a Python tag, a missing file. Each gives exactly one error line naming the file and
the problem, exit code != 0, and runs no code from the file (a pickle whose __reduce__ would
create a marker file is refused by ``torch.load(weights_only=True)``; YAML is ``safe_load``ed)."""

from __future__ import annotations

import os
import pickle
import random
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from adnode_ros.cli import main as cli_main
from adnode_ros.dynamics import CheckpointError, create_model, load_model, save_model

REPO = Path(__file__).resolve().parents[2]
SAMPLE_BAG = REPO / "bags/diffdrive_sample"
NODE_TIMEOUT_S = 120


class Evil:
    """Unpickling this runs ``touch <marker>``."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


@pytest.fixture()
def env(request) -> dict[str, str]:
    domain = random.Random(f"{os.getpid()}-{request.node.name}").randint(150, 199)
    return {**os.environ, "ROS_DOMAIN_ID": str(domain),
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


def run_node(node: str, ros_args: list[str], env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", f"adnode_ros.nodes.{node}", "--ros-args",
                           *ros_args], capture_output=True, text=True, env=env,
                          timeout=NODE_TIMEOUT_S, check=False)


def one_error_line(stderr: str, *words: str) -> str:
    """The only non-empty stderr line: an ``error:`` naming ``words``, no traceback."""
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    assert lines[0].startswith(("error:", "adnode ")), lines[0]
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]


@pytest.fixture(scope="module")
def good_checkpoint(tmp_path_factory) -> Path:
    torch.manual_seed(0)
    return save_model(create_model("diffdrive", "adnode_p2"),
                      tmp_path_factory.mktemp("ckpt") / "good")


def bad_checkpoint(good: Path, tmp_path: Path, kind: str) -> Path:
    """A copy of ``good`` with its weights file (or config) made ``kind``."""
    path = tmp_path / kind
    shutil.copytree(good, path)
    weights = path / "model.pt"
    marker = tmp_path / "pwned"
    if kind == "truncated":
        data = weights.read_bytes()
        weights.write_bytes(data[:len(data) // 3])
    elif kind == "corrupt":
        weights.write_bytes(os.urandom(4096))
    elif kind == "whole_module":   # foreign: a pickled nn.Module, not a state_dict
        torch.save(create_model("diffdrive", "adnode_p2"), weights)
    elif kind == "foreign_config":   # another project's checkpoint directory
        (path / "config.json").write_text('{"architectures": ["BertModel"], "vocab_size": 3}')
    elif kind == "malicious_zip":   # torch.save of a dict holding a malicious object
        torch.save({"w": torch.zeros(2), "payload": Evil(marker)}, weights)
    elif kind == "malicious_pickle":   # a plain (legacy, non-zip) pickle stream
        weights.write_bytes(pickle.dumps({"payload": Evil(marker)}))
    else:
        raise AssertionError(kind)
    return path


CHECKPOINT_PROBLEMS = {
    "truncated": "model.pt: corrupt or truncated",
    "corrupt": "model.pt: corrupt or truncated",
    "whole_module": "not a plain tensor state_dict",
    "foreign_config": "config.json: format_version None is not supported",
    "malicious_zip": "not a plain tensor state_dict",
    "malicious_pickle": "not a plain tensor state_dict",
}


@pytest.mark.parametrize("kind", sorted(CHECKPOINT_PROBLEMS))
def test_bad_checkpoints_are_refused_without_running_their_code(good_checkpoint, tmp_path,
                                                                kind):
    path = bad_checkpoint(good_checkpoint, tmp_path, kind)
    with pytest.raises(CheckpointError, match=CHECKPOINT_PROBLEMS[kind]) as err:
        load_model(path, robot="diffdrive")
    assert str(path) in str(err.value) and "\n" not in str(err.value)
    assert not (tmp_path / "pwned").exists()


@pytest.mark.parametrize(("node", "kind"), [("mppi_planner", "malicious_zip"),
                                            ("latent_inference", "malicious_pickle"),
                                            ("mppi_planner", "truncated")])
def test_nodes_refuse_a_bad_checkpoint_with_one_line(good_checkpoint, tmp_path, env, node,
                                                     kind):
    path = bad_checkpoint(good_checkpoint, tmp_path, kind)
    out = run_node(node, ["-p", f"model_path:={path}"], env)
    assert out.returncode == 2, out
    one_error_line(out.stderr, str(path / "model.pt"), CHECKPOINT_PROBLEMS[kind])
    assert not (tmp_path / "pwned").exists()


def bad_bag(tmp_path: Path, kind: str) -> Path:
    """A copy of the shipped sample bag made ``kind``."""
    path = tmp_path / f"bag_{kind}"
    shutil.copytree(SAMPLE_BAG, path)
    mcap = path / "diffdrive_sample_0.mcap"
    data = bytearray(mcap.read_bytes())
    if kind == "truncated":
        mcap.write_bytes(bytes(data[:len(data) // 2]))
    elif kind == "corrupt":
        mcap.write_bytes(bytes(data[:8]) + os.urandom(len(data) - 8))
    elif kind == "foreign":   # a ROS 1 bag under the name rosbag2 expects
        mcap.write_bytes(b"#ROSBAG V2.0\n" + os.urandom(4096))
    elif kind == "metadata_python_tag":   # YAML that would run code if not safe_load-ed
        (path / "metadata.yaml").write_text(
            f'rosbag2_bagfile_information: !!python/object/apply:os.system '
            f'["touch {tmp_path / "pwned"}"]\n')
    else:
        raise AssertionError(kind)
    return path


BAG_KINDS = ("truncated", "corrupt", "foreign", "metadata_python_tag")


@pytest.mark.parametrize("kind", BAG_KINDS)
def test_bad_bags_give_one_line_from_bag_info_and_train(tmp_path, capsys, kind):
    path = bad_bag(tmp_path, kind)
    assert cli_main(["bag", "info", str(path)]) == 1
    one_error_line(capsys.readouterr().err, str(path))
    assert cli_main(["train", "diffdrive", "--model", "adnode_p2", "--data", str(path),
                     "--out", str(tmp_path / "models"), "--profile", "quick"]) == 1
    err = capsys.readouterr().err
    assert str(path) in err.strip().splitlines()[-1] and "Traceback" not in err
    assert not (tmp_path / "pwned").exists()


@pytest.mark.parametrize("kind", ["truncated", "foreign"])
def test_bag_player_refuses_a_bad_bag_with_one_line(tmp_path, env, kind):
    path = bad_bag(tmp_path, kind)
    out = run_node("bag_player", ["-p", f"bag:={path}"], env)
    assert out.returncode != 0, out
    one_error_line(out.stderr, str(path), "diffdrive_sample_0.mcap")


PARAMS = {
    "unknown": ("state_estimator:\n  ros__parameters:\n    fpz: 50.0\n",
                "unknown parameter(s) fpz"),
    "ill_typed": ("state_estimator:\n  ros__parameters:\n    fps: fast\n",
                  "parameter 'fps'"),
    "ill_typed_list": ("state_estimator:\n  ros__parameters:\n    fps: [50.0, 60.0]\n",
                       "parameter 'fps'"),
    "bad_yaml": ("state_estimator:\n  ros__parameters:\n    fps: [50\n", "not valid YAML"),
    "not_a_mapping": ("- fps\n- 50\n", "maps node names"),
    "python_tag": (("state_estimator:\n  ros__parameters:\n    fps: !!python/object/apply:"
                   "os.system ['touch {marker}']\n"), "not valid YAML"),
}


@pytest.mark.parametrize("kind", sorted(PARAMS))
def test_bad_params_files_give_one_line_naming_the_file(tmp_path, env, kind):
    text, problem = PARAMS[kind]
    path = tmp_path / f"{kind}.yaml"
    path.write_text(text.format(marker=tmp_path / "pwned"))
    out = run_node("state_estimator", ["--params-file", str(path)], env)
    assert out.returncode == 2, out
    one_error_line(out.stderr, str(path), problem)
    assert not (tmp_path / "pwned").exists()


def test_a_missing_params_file_and_one_of_several(tmp_path, env):
    out = run_node("state_estimator", ["--params-file", str(tmp_path / "absent.yaml")], env)
    assert out.returncode == 2
    one_error_line(out.stderr, str(tmp_path / "absent.yaml"), "No such file")
    # the unknown parameter is in the second of two files: that one is named
    good = REPO / "src/adnode_ros/config/state_estimator.yaml"
    extra = tmp_path / "extra.yaml"
    extra.write_text("state_estimator:\n  ros__parameters:\n    frames_per_stepp: 2\n")
    out = run_node("state_estimator", ["--params-file", str(good), "--params-file", str(extra)],
                   env)
    assert out.returncode == 2
    line = one_error_line(out.stderr, str(extra), "unknown parameter(s) frames_per_stepp")
    assert str(good) not in line
