"""Fixtures shared by the in-process node tests."""

from __future__ import annotations

import pytest
import torch
from adnode_ros.dynamics import create_model, save_model


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    """An untrained AD-NODE Phase 2 diff-drive checkpoint (history latent, M = 5): the node
    logic under test does not need a good model."""
    path = tmp_path_factory.mktemp("model") / "adnode_p2"
    torch.manual_seed(0)
    save_model(create_model("diffdrive", "adnode_p2"), path)
    return path
