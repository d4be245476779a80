"""The rooms meet at core: every import in the source tree, parsed, against the layering the README states."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ROOMS = ("sampling", "annotate", "analysis", "model", "baselines", "pipeline", "viewer")


def imported_modules(folder: Path, root: Path) -> dict[str, set[str]]:
    """``{file: modules it imports}`` (absolute names; relative imports resolved within the room)."""
    out = {}
    for path in sorted(folder.rglob("*.py")):
        names = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    names.add(f"relative.{node.module or ''}")
                else:
                    names |= {node.module, *(f"{node.module}.{a.name}" for a in node.names)}
        out[str(path.relative_to(root))] = names
    return out


def offending(folder: str, forbidden: tuple[str, ...], allowed: tuple[str, ...] = (), root: Path = ROOT) -> list[str]:
    """``file: module`` for each import in ``folder`` starting with a ``forbidden`` prefix, unless ``allowed``."""
    return sorted(f"{path}: {name}" for path, names in imported_modules(root / folder, root).items() for name in names
                  if name.startswith(forbidden) and name not in allowed)


def test_core_imports_no_room() -> None:
    assert offending("cocotasks", tuple(f"cocotasks.{room}" for room in ROOMS)) == []


@pytest.mark.parametrize("room", ["analysis", "sampling", "viewer"])
def test_analysis_and_sampling_import_neither_model_nor_baselines(room: str) -> None:
    assert offending(room, ("cocotasks.model", "cocotasks.baselines", "cocotasks.pipeline")) == []


def test_baselines_use_only_the_face_of_model() -> None:
    face = tuple(f"cocotasks.model.{name}" for name in __import__("cocotasks.model").model.__all__)
    assert offending("baselines", ("cocotasks.model.", "cocotasks.analysis", "cocotasks.pipeline"), face) == []


def test_model_imports_no_baseline_or_analysis() -> None:
    assert offending("model", ("cocotasks.baselines", "cocotasks.analysis", "cocotasks.pipeline")) == []


def test_the_checker_sees_a_deep_import(tmp_path: Path) -> None:
    (tmp_path / "baselines").mkdir()
    source = "from cocotasks.model.data import Batch\nfrom cocotasks.model import preset\n"
    (tmp_path / "baselines" / "x.py").write_text(source)
    found = offending("baselines", ("cocotasks.model.",), ("cocotasks.model.preset",), root=tmp_path)
    assert found == ["baselines/x.py: cocotasks.model.data", "baselines/x.py: cocotasks.model.data.Batch"]
