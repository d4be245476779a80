"""Small demo worlds generated once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest

from cocotasks.demo.world import generate_world


@pytest.fixture(scope="session")
def small_world(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The ``--small`` world of seed 0."""
    return generate_world(tmp_path_factory.mktemp("world") / "small", seed=0, small=True, progress=False)
