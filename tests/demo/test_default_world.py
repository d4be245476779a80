"""The default-sized world: agreement like the paper's, enough data per task (slow)."""

from __future__ import annotations

from pathlib import Path

import orjson
import pytest

from cocotasks.demo.world import generate_world


@pytest.mark.slow
def test_default_world_agreement_and_coverage(tmp_path: Path) -> None:
    out = generate_world(tmp_path / "world", seed=0, progress=False)
    summary = orjson.loads((out / "world.json").read_bytes())
    assert summary["images"] == 1500
    for row in summary["tasks"]:
        assert 0.86 <= row["agreement"] <= 0.97, row
        assert row["images"] >= (200 if row["split"] == "train" else 80), row
        assert 0.1 <= row["preferred"] / row["objects"] <= 0.4, row
