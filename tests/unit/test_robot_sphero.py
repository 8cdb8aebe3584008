"""robots/sphero: the spec, heading conventions, texture layouts, and that the feature map, the
models and the training settings take the Sphero layout."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from adnode_ros.dynamics import create_model
from adnode_ros.dynamics.config import KINDS
from adnode_ros.dynamics.features import StateLayout
from adnode_ros.hardware.sphero_commands import SpheroCommandMapper
from adnode_ros.robots import ROBOT_NAMES, get_robot
from adnode_ros.robots.sphero import (
    ASSIGNED_FRICTION,
    LayoutError,
    heading_deg_to_yaw,
    layout_from_mapping,
    read_layout,
    state_from_pose_velocity,
    yaw_to_heading_deg,
)
from adnode_ros.training.prediction import step_errors
from adnode_ros.training.settings import TrainSettings

SPEC = get_robot("sphero")
TABLE = {"x": [-1.27, 1.27], "y": [-0.635, 0.635]}


def test_spec_is_the_papers_layout_at_exactly_four_sixtieths_of_a_second():
    assert "sphero" in ROBOT_NAMES
    assert SPEC.state_labels == ("x", "y", "cos_theta", "sin_theta", "vx", "vy", "omega")
    assert SPEC.action_labels == ("u_forward", "u_turn")
    assert SPEC.action_low == (-1.0, -math.pi / 4) and SPEC.action_high == (1.0, math.pi / 4)
    assert SPEC.dt == 4 / 60 and round(SPEC.dt * 60) == 4
    assert SPEC.history_len == 5
    assert SPEC.env_factor_labels == ("friction",)
    assert SPEC.command_topic == "/cmd_vel" and SPEC.command_fields == ("linear.x", "angular.z")
    assert ASSIGNED_FRICTION == {"table": 0.5, "paper": 0.2}
    np.testing.assert_allclose(SPEC.clip_action(np.array([2.0, -3.0])), [1.0, -math.pi / 4])


def test_odometry_round_trip_and_body_frame_twist():
    th = 2.5
    state = state_from_pose_velocity(0.3, -0.2, th, 0.4, -0.1)
    pos, quat, lin, ang = SPEC.state_to_odom(state)
    # body frame: forward = v · heading, lateral = v · left normal
    assert lin[0] == pytest.approx(0.4 * math.cos(th) - 0.1 * math.sin(th))
    assert lin[1] == pytest.approx(-0.4 * math.sin(th) - 0.1 * math.cos(th))
    assert ang.tolist() == [0.0, 0.0, 0.0]
    np.testing.assert_allclose(SPEC.odom_to_state(pos, quat, lin, ang), state, atol=1e-12)


def test_positive_u_turn_grows_the_world_yaw_through_the_drivers_mapping():
    yaw0 = 0.3
    mapper = SpheroCommandMapper(yaw_to_heading_deg(yaw0))
    mapper.command(0.0, 0.2)
    assert heading_deg_to_yaw(mapper.heading_deg) == pytest.approx(yaw0 + 0.2)
    assert heading_deg_to_yaw(yaw_to_heading_deg(-3.0, 1.0), 1.0) == pytest.approx(-3.0)
    assert yaw_to_heading_deg(math.pi / 2) == pytest.approx(270.0)   # clockwise degrees


def test_shipped_layouts_read_and_label_textures():
    bare, paper = read_layout("bare_table"), read_layout("all_paper")
    assert bare.friction_at(np.array([[0.0, 0.0], [1.2, 0.6]])).tolist() == [0.5, 0.5]
    assert paper.friction_at(np.array([[0.0, 0.0], [1.2, 0.6]])).tolist() == [0.2, 0.2]
    l1, l2 = read_layout("layout1"), read_layout("layout2.yaml")
    assert l1.texture_at([0.0, 0.0]) == "paper" and l1.texture_at([-1.0, 0.0]) == "table"
    assert l2.texture_at([-1.0, 0.0]) == "paper" and l2.texture_at([0.0, 0.0]) == "table"
    for lay in (bare, paper, l1, l2):
        assert lay.table.size == pytest.approx((2.54, 1.27))
        assert lay.on_table([1.2, 0.6]) and not lay.on_table([1.3, 0.0])
        assert not lay.on_table([1.2, 0.0], margin=0.1)


def test_later_patches_lie_on_top_and_friction_can_be_overridden():
    lay = layout_from_mapping({
        "table": TABLE, "friction": {"paper": 0.25, "cloth": 0.7},
        "patches": [{"texture": "paper", "x": [0, 1], "y": [0, 0.5]},
                    {"texture": "cloth", "x": [0.5, 1], "y": [0, 0.5]}]}, "test.yaml")
    assert lay.friction_at(np.array([[0.2, 0.2], [0.7, 0.2], [-0.5, 0.0]])).tolist() == \
        [0.25, 0.7, 0.5]
    assert lay.textures == ("table", "paper", "cloth") and lay.name == "layout"


@pytest.mark.parametrize("doc, match", [
    ({"patches": []}, "missing table"),
    ({"table": TABLE, "tabel": 1}, "unknown key"),
    ({"table": {"x": [1, 0], "y": [0, 1]}}, "x_min < x_max"),
    ({"table": TABLE, "patches": [{"texture": "felt", "x": [0, 1], "y": [0, 1]}]},
     "texture 'felt' has no friction"),
    ({"table": TABLE, "patches": [{"x": [0, 1], "y": [0, 1]}]}, r"patches\[0\]: needs a texture"),
    ({"table": TABLE, "friction": {"paper": -0.1}}, "must be > 0"),
])
def test_bad_layouts_name_file_and_entry(doc, match):
    with pytest.raises(LayoutError, match=match) as err:
        layout_from_mapping(doc, "bad.yaml")
    assert str(err.value).startswith("bad.yaml")


def test_unreadable_layout_file_is_one_clear_error(tmp_path):
    with pytest.raises(LayoutError, match="cannot read layout file"):
        read_layout(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("table: [\n")
    with pytest.raises(LayoutError, match="not valid YAML"):
        read_layout(bad)


def _history(theta0: float, turn: float, speed: float) -> torch.Tensor:
    """[1, 5, 7] states of a robot driving at ``speed`` along its heading, turning ``turn``
    rad per step from heading ``theta0``, starting at (0.3, −0.2)."""
    rows, p = [], np.array([0.3, -0.2])
    for k in range(5):
        th = theta0 + k * turn
        v = speed * (1 + 0.1 * k) * np.array([math.cos(th), math.sin(th)])
        rows.append([p[0], p[1], math.cos(th), math.sin(th), v[0], v[1], turn / SPEC.dt])
        p = p + v * SPEC.dt
    return torch.tensor([rows], dtype=torch.float64)


def test_feature_map_reads_heading_vector_and_robot_frame_history():
    lay = StateLayout(SPEC)
    assert lay.feature_dim == 5          # cos, sin, vx, vy, ω (position is invariant)
    assert lay.history_dim == 8          # (forward, lateral, turn, ω) and their changes
    a, b = _history(0.2, 0.1, 0.5), _history(2.9, 0.1, 0.5)
    ha, hb = lay.history_features(a), lay.history_features(b)
    torch.testing.assert_close(ha, hb)   # the same manoeuvre pointing elsewhere
    np.testing.assert_allclose(ha[0, 1:, 3].numpy(), 0.1, atol=1e-12)   # turn per step, rad
    np.testing.assert_allclose(ha[0, :, 2].numpy(), 0.1 / SPEC.dt, atol=1e-12)   # ω, rad/s
    np.testing.assert_allclose(ha[0, :, 1].numpy(), 0.0, atol=1e-12)    # no lateral speed
    np.testing.assert_allclose(ha[0, :, 0].numpy(), 0.5 * (1 + 0.1 * np.arange(5)))
    turned = lay.history_features(_history(0.2, -0.3, 0.5))
    np.testing.assert_allclose(turned[0, 1:, 3].numpy(), -0.3, atol=1e-12)
    x = torch.tensor([[0.0, 0.0, 2.0, 2.0, 0.1, 0.0, 0.3]])
    np.testing.assert_allclose(lay.canonical(x)[0, 2:4].numpy(), [0.5 ** 0.5] * 2)
    np.testing.assert_allclose(lay.canonical(x)[0, [0, 1, 4, 5, 6]].numpy(),
                               [0, 0, 0.1, 0, 0.3], rtol=1e-6)


@pytest.mark.parametrize("kind", KINDS)
def test_every_model_kind_takes_the_sphero_state(kind):
    torch.manual_seed(0)
    model = create_model("sphero", kind)
    state = _history(0.4, 0.05, 0.3)[:, -1].float().repeat(3, 1)
    actions = torch.tensor([[0.5, 0.2]] * 3).unsqueeze(1).repeat(1, 4, 1)
    if model.uses_env:
        z = model.encode_env(torch.tensor([[0.5], [0.2], [0.35]]))
    else:
        z = model.encode_history(torch.cat([_history(0.4, 0.05, 0.3).float(),
                                            torch.zeros(1, 5, 2)], -1).repeat(3, 1, 1))
    out = model.rollout(state, actions, z)
    assert out.shape == (3, 4, 7) and torch.all(torch.isfinite(out))
    torch.testing.assert_close(out[..., 2:4].norm(dim=-1), torch.ones(3, 4))


def test_training_settings_and_prediction_errors_accept_the_sphero():
    s = TrainSettings.for_profile("sphero", "adnode_p2", "quick")
    assert s.window_horizon() == 20 and s.phase1.curriculum[-1] == 20
    truth = np.array([state_from_pose_velocity(0, 0, 3.1, 0, 0)])[None]
    pred = np.array([state_from_pose_velocity(0.03, 0.04, -3.1, 0.1, 0.0)])[None]
    err = step_errors(SPEC, pred, truth)
    assert err["position"][0] == pytest.approx(0.05)
    assert err["velocity"][0] == pytest.approx(0.1)
    assert err["heading"][0] == pytest.approx(2 * math.pi - 6.2)   # across ±π
