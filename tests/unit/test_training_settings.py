"""Training settings: the paper's values in the full profile, a smaller quick profile, YAML-
style round trip, and clear errors."""

from __future__ import annotations

import pytest
from adnode_ros.dynamics import KINDS
from adnode_ros.training import TrainSettings


def test_full_profile_has_the_papers_values():
    quad = TrainSettings.for_profile("quadrotor", "adnode_p2", "full")
    assert quad.phase1.curriculum == tuple(range(1, 31))
    assert (quad.phase1.epochs_per_stage, quad.phase1.batch_size) == (10, 1024)
    assert (quad.phase1.lr_start, quad.phase1.lr_end) == (1e-3, 1e-4)
    # the quadrotor's Phase 2 stages take the paper's diff-drive values (settings.py says why)
    assert (quad.phase2.epochs, quad.phase2.batch_size, quad.phase2.lr) == (100, 128, 1e-3)
    quad_mlp = TrainSettings.for_profile("quadrotor", "mlp_p2", "full").mlp_p2
    assert (quad_mlp.epochs, quad_mlp.batch_size, quad_mlp.lr) == (100, 128, 1e-3)
    dd = TrainSettings.for_profile("diffdrive", "adnode_p2", "full")
    assert dd.phase1.curriculum == tuple(range(1, 21))
    assert (dd.phase1.batch_size, dd.phase1.lr_start, dd.phase1.lr_end) == (512, 1e-3, 1e-4)
    assert (dd.phase2.batch_size, dd.phase2.lr) == (128, 1e-3)
    assert (dd.mlp_p1.epochs, dd.mlp_p1.lr, dd.mlp_p1.batch_size) == (100, 1e-4, 128)
    assert (dd.mlp_p2.epochs, dd.mlp_p2.lr, dd.mlp_p2.batch_size) == (15, 5e-5, 128)
    assert (dd.cadm.epochs, dd.cadm.lr, dd.cadm.batch_size, dd.cadm.backward_weight) == \
        (30, 1e-4, 256, 0.5)
    assert (dd.meta.epochs, dd.meta.lr, dd.meta.batch_size, dd.meta.kl_weight) == \
        (50, 1e-4, 256, 1e-2)
    assert (dd.nz, dd.solver, dd.device) == (8, "euler", "cpu")


@pytest.mark.parametrize("robot", ("diffdrive", "quadrotor", "msd"))
def test_quick_profile_is_smaller(robot):
    full = TrainSettings.for_profile(robot, "adnode_p2", "full")
    quick = TrainSettings.for_profile(robot, "adnode_p2", "quick")
    assert max(quick.phase1.curriculum) == max(full.phase1.curriculum)
    assert len(quick.phase1.curriculum) * quick.phase1.epochs_per_stage < \
        len(full.phase1.curriculum) * full.phase1.epochs_per_stage
    for stage in ("phase2", "mlp_p1", "mlp_p2", "cadm", "meta"):
        assert getattr(quick, stage).epochs < getattr(full, stage).epochs


@pytest.mark.parametrize("kind", KINDS)
def test_window_horizon_and_stages(kind):
    s = TrainSettings.for_profile("quadrotor", kind, "quick")
    assert s.window_horizon() == 30
    assert set(s.to_dict(relevant_only=True)) >= set(s.stages())
    assert TrainSettings.from_dict(s.to_dict()) == s


def test_from_dict_overrides_and_rejects_unknown_keys():
    s = TrainSettings.from_dict({"robot": "msd", "kind": "adnode_p1", "profile": "quick",
                                 "phase1": {"curriculum": [1, 3], "epochs_per_stage": 1}})
    assert s.phase1.curriculum == (1, 3) and s.phase1.batch_size == 512
    with pytest.raises(ValueError, match="unknown keys in training settings 'phase1'"):
        TrainSettings.from_dict({"robot": "msd", "kind": "adnode_p1", "phase1": {"epoch": 1}})
    with pytest.raises(ValueError, match="unknown training settings keys"):
        TrainSettings.from_dict({"robot": "msd", "kind": "adnode_p1", "lr": 1})


def test_bad_names_are_clear_errors():
    with pytest.raises(ValueError, match="unknown model kind 'lstm'"):
        TrainSettings.for_profile("msd", "lstm")
    with pytest.raises(ValueError, match="unknown profile 'slow'"):
        TrainSettings.for_profile("msd", "cadm", "slow")
    with pytest.raises(ValueError, match="unknown robot"):
        TrainSettings.for_profile("boat", "cadm")
