"""Shared fixtures: the real reference data beside the project, skipped cleanly when absent."""

from __future__ import annotations

import os
import sys
from collections import Counter
from pathlib import Path

import pytest

from cocotasks.io import jsonio

DEFAULT_SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
SHARED_DATA = Path(os.environ.get("COCOTASKS_SHARED_DATA", DEFAULT_SHARED_DATA))


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``../shared/data`` (or $COCOTASKS_SHARED_DATA); the test is skipped when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"reference data not found at {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture
def json_reads(monkeypatch: pytest.MonkeyPatch) -> Counter[Path]:
    """How many times each JSON file is read from now on (every reader goes through ``read_json_bytes``,
    called in ``jsonio`` or imported by name into a format's module)."""
    reads: Counter[Path] = Counter()
    read_bytes = jsonio.read_json_bytes

    def counting(path: str | Path) -> bytes:
        reads[Path(path)] += 1
        return read_bytes(path)

    for module in [jsonio, *(m for name, m in sys.modules.items() if name.startswith("cocotasks."))]:
        if getattr(module, "read_json_bytes", None) is read_bytes:
            monkeypatch.setattr(module, "read_json_bytes", counting)
    return reads
