"""The house's layout as a test: every import of the product code, resolved, against the layering of the docs.

An import is any ``import``/``from`` statement (relative ones resolved, inside functions too) and any string that
names a module of the toolkit (``importlib.import_module``, ``importlib.resources.files``, the command table), so
that a room cannot reach into another through a string or another package's resources.
"""

from __future__ import annotations

import ast
import re
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
# top-level folder -> its package (pyproject's package-dir)
MAPPED = {"sampling": "sampling", "annotate": "annotate", "analysis": "analysis", "model": "model",
          "baselines": "baselines", "pipeline": "pipeline", "viewer": "viewer"}
ROOMS = (*MAPPED, "demo", "web")
CORE, FORMATS, TOP = "core", "io", "cli"
# room -> the rooms (besides core and formats) whose modules it may import; "model face" = cocotasks.model itself
MAY_IMPORT: dict[str, set[str]] = {
    FORMATS: set(),
    CORE: set(),
    "demo": set(),
    "sampling": set(),
    "analysis": set(),
    "model": set(),
    "web": set(),
    "annotate": {"web"},
    "viewer": {"web"},
    "baselines": {"model face"},
    "pipeline": {"demo", "sampling", "annotate", "analysis", "model", "baselines"},
    TOP: set(ROOMS),
}
MODULE_STRING = re.compile(r"^cocotasks(?:\.\w+)+(?=$|:)")


def module_files(root: Path) -> dict[str, Path]:
    """``{dotted module name: file}`` of every product module under ``root``."""
    out = {}
    folders = {"cocotasks": root / "cocotasks", **{f"cocotasks.{pkg}": root / folder for folder, pkg in MAPPED.items()}}
    for package, folder in folders.items():
        for path in folder.rglob("*.py"):
            parts = path.relative_to(folder).with_suffix("").parts
            name = ".".join((package, *parts))
            out[name.removesuffix(".__init__")] = path
    return out


def room_of(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1:
        return CORE
    if parts[1] == FORMATS:
        return FORMATS
    if parts[1] == "cli":
        return TOP
    if parts[1] in ROOMS:
        return parts[1]
    return CORE


def imports_of(module: str, path: Path, known: dict[str, Path]) -> Iterator[str]:
    """Every toolkit module ``module`` imports: statements (relative ones resolved) and module-name strings."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            for alias in node.names:
                yield f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            match = MODULE_STRING.match(node.value)
            if match:
                yield match.group(0)


def resolve(name: str, known: dict[str, Path]) -> str | None:
    """The product module a dotted name lands in (its longest known prefix), or None outside the toolkit."""
    while name:
        if name in known:
            return name
        name = name.rpartition(".")[0]
    return None


def import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    known = module_files(root)
    graph = {}
    for module, path in known.items():
        targets = {resolve(name, known) for name in imports_of(module, path, known) if name.startswith("cocotasks")}
        graph[module] = {t for t in targets if t and t != module}
    return graph


def allowed(source: str, target: str) -> bool:
    src, dst = room_of(source), room_of(target)
    if dst == FORMATS:
        return True
    if src == FORMATS:
        return False
    if dst == CORE or src == dst:
        return True
    permitted = MAY_IMPORT[src]
    return dst in permitted or (target == "cocotasks.model" and "model face" in permitted)


def forbidden_imports(root: Path = ROOT) -> list[str]:
    graph = import_graph(root)
    return sorted(f"{source} -> {target}" for source, targets in graph.items() for target in targets
                  if not allowed(source, target))


def cycles(root: Path = ROOT) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    graph = import_graph(root)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for nxt in graph.get(node, ()):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                item = stack.pop()
                component.append(item)
                if item == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_no_room_imports_what_the_layering_forbids() -> None:
    assert forbidden_imports() == []


def test_no_import_cycle_between_files() -> None:
    assert cycles() == []


def floors(package: str, root: Path = ROOT) -> dict[str, int]:
    """Per module of ``package``: the length of the longest chain of imports from it down through ``package``'s
    modules (a module that imports none of them stands on floor 1)."""
    graph = import_graph(root)
    inside = {m for m in graph if m == package or m.startswith(package + ".")}
    found: dict[str, int] = {}

    def floor(module: str) -> int:
        if module not in found:
            found[module] = 1 + max((floor(m) for m in graph[module] if m in inside), default=0)
        return found[module]

    return {m: floor(m) for m in sorted(inside)}


def test_floors_count_the_longest_import_chain(tree: Path) -> None:
    (tree / "annotate" / "a_top.py").write_text("from cocotasks.annotate.a_middle import VALUE\n")
    (tree / "annotate" / "a_middle.py").write_text("from cocotasks.annotate.a_bottom import VALUE\n")
    (tree / "annotate" / "a_bottom.py").write_text("VALUE = 1\n")
    found = floors("cocotasks.annotate", tree)
    assert [found[f"cocotasks.annotate.a_{n}"] for n in ("bottom", "middle", "top")] == [1, 2, 3]


def test_the_annotation_server_stands_on_at_most_eight_floors() -> None:
    found = floors("cocotasks.annotate")
    assert max(found.values()) <= 8, sorted(found.items(), key=lambda item: -item[1])[:10]


def private_imports(root: Path = ROOT) -> list[str]:
    """``file: name`` for each ``from X import _name`` of another module's private name."""
    found = []
    for folder in ("cocotasks", *MAPPED):
        for path in sorted((root / folder).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.ImportFrom):
                    found += [f"{path.relative_to(root)}: {alias.name}" for alias in node.names
                              if alias.name.startswith("_") and not alias.name.startswith("__")]
    return found


def test_no_module_imports_another_modules_private_names() -> None:
    assert private_imports() == []


@pytest.fixture
def tree(tmp_path: Path) -> Path:
    """A copy of the product code to plant imports into."""
    for folder in ("cocotasks", *MAPPED):
        shutil.copytree(ROOT / folder, tmp_path / folder, ignore=shutil.ignore_patterns("__pycache__", "static",
                                                                                         "templates", "data"))
    return tmp_path


@pytest.mark.parametrize(("where", "source", "expected"), [
    ("baselines/planted.py", "from ..model.data import Batch\n",
     "cocotasks.baselines.planted -> cocotasks.model.data"),
    ("viewer/planted.py", "from cocotasks.analysis import qualitative\n",
     "cocotasks.viewer.planted -> cocotasks.analysis"),
    ("viewer/planted.py", "from cocotasks.analysis import show\n",
     "cocotasks.viewer.planted -> cocotasks.analysis.show"),
    ("analysis/planted.py", "import importlib\nimportlib.import_module('cocotasks.model.train')\n",
     "cocotasks.analysis.planted -> cocotasks.model.train"),
    ("viewer/planted.py", "from importlib import resources\nresources.files('cocotasks.annotate')\n",
     "cocotasks.viewer.planted -> cocotasks.annotate"),
    ("cocotasks/io/planted.py", "from ..catalogue import Catalogue\n",
     "cocotasks.io.planted -> cocotasks.catalogue"),
    ("cocotasks/planted.py", "from cocotasks.sampling import draw\n",
     "cocotasks.planted -> cocotasks.sampling.draw"),
    ("annotate/planted.py", "def f():\n    from cocotasks.model import train\n",
     "cocotasks.annotate.planted -> cocotasks.model.train"),
])
def test_a_planted_forbidden_import_fails_the_layout(tree: Path, where: str, source: str, expected: str) -> None:
    (tree / where).write_text(source)
    assert expected in forbidden_imports(tree)


def test_a_planted_private_import_fails_the_layout(tree: Path) -> None:
    (tree / "annotate" / "planted.py").write_text("from .importer import _image_row\n")
    assert "annotate/planted.py: _image_row" in private_imports(tree)


def test_a_planted_cycle_fails_the_layout(tree: Path) -> None:
    (tree / "sampling" / "planted_a.py").write_text("from . import planted_b\n")
    (tree / "sampling" / "planted_b.py").write_text("from cocotasks.sampling import planted_a\n")
    assert ["cocotasks.sampling.planted_a", "cocotasks.sampling.planted_b"] in cycles(tree)
