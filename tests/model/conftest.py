"""Fixtures of the model tests: a synthetic world (task files, features, detections, images)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.model.synthetic import make_world


@pytest.fixture(scope="session")
def world(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """120 images over three tasks, with features and detections (no JPEGs)."""
    return make_world(tmp_path_factory.mktemp("world"), n_images=120, seed=0)


@pytest.fixture(scope="session")
def image_world(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A dozen images with JPEGs, for feature extraction and fine-tuning."""
    return make_world(tmp_path_factory.mktemp("image_world"), n_images=12, seed=1, images=True)


@pytest.fixture(scope="session", autouse=True)
def one_torch_thread() -> None:
    """Small networks run faster on one thread, and the test machine's cores are shared."""
    import torch

    torch.set_num_threads(1)
