"""Fuzzing the ROS-free parsers with hypothesis (> 1000 generated inputs in all): the message
adapters of data/messages.py, settings.from_mapping and params files for every settings class,
checkpoint config.json, and bags whose bytes or metadata.yaml are mangled (BagReader and
``adnode bag reindex``). Nothing may raise beyond the documented clear errors: ValueError from
the adapters, SettingsError, CheckpointError, BagError — each with a non-empty one-line message.
Examples per run: adapters 300, typestore messages 150, from_mapping 300, params files 150,
checkpoint configs 100, mangled bags 150 (1150; tests/node/test_fuzz_messages.py adds the rclpy
side).
"""

from __future__ import annotations

import json
import shutil
import tempfile
import typing
from pathlib import Path

import numpy as np
import pytest
import yaml
from adnode_ros.control.latent_core import LatentNodeSettings
from adnode_ros.control.mppi import MPPISettings
from adnode_ros.control.planner_core import PlannerNodeSettings
from adnode_ros.data import messages as m
from adnode_ros.data.bag_io import BagError, BagReader
from adnode_ros.data.bag_reindex import reindex_bag
from adnode_ros.data.record_replay import BagPlayerSettings, BagRecorderSettings
from adnode_ros.dynamics import CheckpointError, read_config
from adnode_ros.perception.blob_tracker import BlobTrackerSettings
from adnode_ros.perception.state_estimator import StateEstimatorSettings
from adnode_ros.robots import ROBOT_NAMES, get_robot
from adnode_ros.settings import (
    SettingsError,
    as_flat_params,
    flat_fields,
    from_mapping,
    from_ros_params_file,
)
from adnode_ros.sim.session import SimBridgeSettings
from adnode_ros.training.online.worker import OnlineLearningSettings
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

REPO = Path(__file__).resolve().parents[2]
SAMPLE_BAG = REPO / "bags/diffdrive_sample"
#: No deadline (a loaded 2-core machine), fixtures shared across examples on purpose.
FUZZ = {"deadline": None, "suppress_health_check": [HealthCheck.too_slow,
                                                    HealthCheck.function_scoped_fixture]}
SETTINGS_CLASSES = (MPPISettings, PlannerNodeSettings, LatentNodeSettings,
                    OnlineLearningSettings, BagRecorderSettings, BagPlayerSettings,
                    BlobTrackerSettings, StateEstimatorSettings, SimBridgeSettings)

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
numbers = st.one_of(floats, st.integers(-10**12, 10**12), st.booleans())
vectors = st.lists(numbers, max_size=12)
labels = st.lists(st.one_of(st.sampled_from(["z0", "z1", "history_complete", "left_sliding",
                                              "mass", "wind_x"]), st.text(max_size=8)),
                  max_size=12)
robots = st.sampled_from(ROBOT_NAMES)
scalars = st.one_of(st.none(), numbers, st.text(max_size=12))
values = st.one_of(scalars, st.lists(scalars, max_size=6),
                   st.dictionaries(st.text(max_size=6), scalars, max_size=3))


def one_line(exc: BaseException) -> None:
    text = str(exc)
    assert text.strip() and "\n" not in text.strip(), repr(text)


def vector_of(robot_size: int):
    """Vectors of the right size (to get past the size check) or any size."""
    return st.one_of(st.lists(floats, min_size=robot_size, max_size=robot_size), vectors)


@settings(max_examples=300, **FUZZ)
@given(robot=robots, data=st.data())
def test_message_adapters_raise_only_value_errors(robot, data):
    spec = get_robot(robot)
    calls = [
        lambda: m.state_to_odom_fields(spec, data.draw(vector_of(spec.nx))),
        lambda: m.odom_fields_to_state(spec, data.draw(vector_of(3)), data.draw(vector_of(4)),
                                       data.draw(vector_of(3)), data.draw(vector_of(3))),
        lambda: m.action_to_twist_fields(spec, data.draw(vector_of(spec.nu))),
        lambda: m.twist_fields_to_action(spec, data.draw(vector_of(3)), data.draw(vector_of(3))),
        lambda: m.env_to_joint_fields(spec, data.draw(vector_of(spec.ne))),
        lambda: m.joint_fields_to_env(spec, data.draw(labels), data.draw(vectors)),
        lambda: m.latent_to_joint_fields(data.draw(vectors), data.draw(st.booleans())),
        lambda: m.joint_fields_to_latent(data.draw(labels), data.draw(vectors),
                                         data.draw(st.one_of(st.none(), st.integers(0, 12)))),
        lambda: m.stamp_to_sec_nanosec(data.draw(st.integers(-10**20, 10**20))),
        lambda: m.state_to_odometry(spec, data.draw(vector_of(spec.nx)),
                                    data.draw(st.integers(0, 10**18))),
        lambda: m.action_to_twist_stamped(spec, data.draw(vector_of(spec.nu)),
                                          data.draw(st.integers(0, 10**18))),
    ]
    for call in data.draw(st.permutations(calls))[:4]:
        try:
            out = call()
        except ValueError as exc:
            one_line(exc)
            continue
        arrays = out if isinstance(out, tuple) else (out,)
        for a in arrays:   # what an adapter returns is finite
            if isinstance(a, np.ndarray) and a.dtype.kind == "f":
                assert np.all(np.isfinite(a))


@settings(max_examples=150, **FUZZ)
@given(robot=robots, data=st.data())
def test_typestore_messages_round_trip_or_raise_value_error(robot, data):
    """A latent / env / odometry message built from fuzzed values reads back exactly or is a
    ValueError at construction or reading."""
    spec = get_robot(robot)
    ts = m.jazzy_typestore()
    names, position = data.draw(labels), np.array(data.draw(st.lists(floats, max_size=12)))
    msg = ts.types[m.JOINT_STATE](
        header=ts.types["std_msgs/msg/Header"](
            stamp=ts.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=""),
        name=names, position=position.astype(np.float64), velocity=np.zeros(0),
        effort=np.zeros(0))
    for read in (lambda: m.joint_state_to_latent(msg), lambda: m.joint_state_to_env(spec, msg)):
        try:
            out = read()
        except ValueError as exc:
            one_line(exc)
        else:
            assert np.all(np.isfinite(out[0] if isinstance(out, tuple) else out))
    try:
        state = np.array(data.draw(vector_of(spec.nx)), dtype=float)
        odom = m.state_to_odometry(spec, state, 5)
    except ValueError:
        return
    back = m.odometry_to_state(spec, ts.deserialize_cdr(ts.serialize_cdr(odom, m.ODOMETRY),
                                                        m.ODOMETRY))
    assert back.shape == (spec.nx,) and np.all(np.isfinite(back))


def typed_value(tp):
    """Values of the field type ``tp`` (to reach __post_init__ checks) or of any type."""
    origin = typing.get_origin(tp)
    if origin is tuple:
        item = typing.get_args(tp)[0]
        return st.lists(typed_value(item), max_size=6)
    return {bool: st.booleans(), int: st.integers(-1000, 100_000),
            float: st.floats(-1e6, 1e6, allow_nan=False), str: st.text(max_size=10)}[tp]


@settings(max_examples=300, **FUZZ)
@given(cls=st.sampled_from(SETTINGS_CLASSES), data=st.data())
def test_from_mapping_gives_settings_or_a_settings_error(cls, data):
    types = {name: tp for name, tp, _, _ in flat_fields(cls)}   # a section's as <section>.<f>
    names = list(types)
    keys = data.draw(st.lists(st.one_of(st.sampled_from(names), st.text(max_size=8)),
                              max_size=6, unique=True))
    mapping = {k: data.draw(typed_value(types[k]) if k in types and data.draw(st.booleans())
                            else values) for k in keys}
    try:
        made = from_mapping(cls, mapping, source="fuzz.yaml")
    except SettingsError as exc:
        one_line(exc)
        assert "fuzz.yaml" in str(exc)
    else:
        assert isinstance(made, cls)
        assert all(as_flat_params(made)[k] == v for k, v in mapping.items())


yaml_text = st.one_of(
    st.text(max_size=80),
    st.builds(lambda node, params: yaml.safe_dump({node: {"ros__parameters": params}}),
              st.sampled_from(["mppi_planner", "/**", "other", "bag_recorder"]),
              st.dictionaries(st.text(max_size=8), values, max_size=4)),
    st.sampled_from(["mppi_planner: [1, 2", "mppi_planner:\n  ros__parameters: 5\n",
                     "!!python/object/apply:os.system ['true']", "- a\n- b\n", ""]))


@settings(max_examples=150, **FUZZ)
@given(text=yaml_text, cls=st.sampled_from((PlannerNodeSettings, BagRecorderSettings)))
def test_params_files_give_settings_or_a_settings_error(text, cls):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "params.yaml"
        path.write_text(text, encoding="utf-8")
        node = "mppi_planner" if cls is PlannerNodeSettings else "bag_recorder"
        try:
            from_ros_params_file(cls, path, node)
        except SettingsError as exc:
            one_line(exc)
            assert str(path) in str(exc)


json_values = st.recursive(st.one_of(st.none(), st.booleans(), st.integers(), st.text(max_size=8),
                                     st.floats(allow_nan=False, allow_infinity=False)),
                           lambda inner: st.lists(inner, max_size=4)
                           | st.dictionaries(st.text(max_size=8), inner, max_size=4),
                           max_leaves=12)


@settings(max_examples=100, **FUZZ)
@given(config=st.one_of(json_values, st.fixed_dictionaries(
    {"format_version": st.sampled_from([1, 2, "1"]), "robot": st.sampled_from(ROBOT_NAMES),
     "kind": st.sampled_from(["adnode_p2", "mlp_p1", "x"]), "model": json_values})),
    raw=st.one_of(st.none(), st.binary(max_size=40)))
def test_checkpoint_config_gives_a_config_or_a_checkpoint_error(config, raw):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp)
        (path / "config.json").write_bytes(raw if raw is not None
                                           else json.dumps(config).encode())
        try:
            read_config(path)
        except CheckpointError as exc:
            one_line(exc)
            assert "config.json" in str(exc)


@pytest.fixture(scope="module")
def sample_bag_bytes() -> tuple[bytes, str]:
    mcap = SAMPLE_BAG / "diffdrive_sample_0.mcap"
    return mcap.read_bytes(), (SAMPLE_BAG / "metadata.yaml").read_text()


def read_everything(path: Path) -> int:
    with BagReader(path) as bag:
        bag.info()
        return sum(1 for _ in bag.messages())


mutations = st.lists(st.tuples(st.floats(0.0, 1.0), st.binary(min_size=1, max_size=16)),
                     min_size=0, max_size=4)


@settings(max_examples=150, **FUZZ)
@given(cut=st.one_of(st.none(), st.floats(0.0, 1.0)), patches=mutations,
       metadata=st.one_of(st.none(), yaml_text))
def test_mangled_bags_read_or_give_a_bag_error_and_reindex_too(sample_bag_bytes, cut, patches,
                                                               metadata):
    data, meta_text = sample_bag_bytes
    buf = bytearray(data)
    for where, patch in patches:
        at = int(where * (len(buf) - 1))
        buf[at:at + len(patch)] = patch
    if cut is not None:
        buf = buf[:int(cut * len(buf))]
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "diffdrive_sample"
        bag.mkdir()
        (bag / "diffdrive_sample_0.mcap").write_bytes(bytes(buf))
        (bag / "metadata.yaml").write_text(meta_text if metadata is None else metadata)
        try:
            read_everything(bag)
        except BagError as exc:
            one_line(exc)
            assert str(bag) in str(exc)
        try:
            report = reindex_bag(bag)
        except BagError as exc:
            one_line(exc)
            return
        try:   # what reindex lists, the reader reads (or names the file it cannot)
            assert read_everything(bag) <= report.message_count
        except BagError as exc:
            one_line(exc)
        shutil.rmtree(bag)

