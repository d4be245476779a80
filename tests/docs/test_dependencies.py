"""The runtime dependencies of pyproject.toml are exactly the third-party packages the product code imports."""

from __future__ import annotations

import ast
import re
import sys
import tomllib
from importlib.metadata import packages_distributions
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
PRODUCT_DIRS = sorted(set(PYPROJECT["tool"]["setuptools"]["package-dir"].values()))
# the postgres extra is no import of ours: SQLAlchemy loads its psycopg dialect from a postgresql+psycopg:// URL
POSTGRES_DIALECT = "postgresql+psycopg://"


def _normal(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def declared() -> set[str]:
    """Distribution names of the runtime dependencies."""
    specs = PYPROJECT["project"]["dependencies"]
    return {_normal(re.match(r"[A-Za-z0-9_.-]+", spec).group()) for spec in specs}


def imported_modules(dirs: list[str]) -> dict[str, str]:
    """Top-level third-party module -> the name of one file of ``dirs`` that imports it."""
    found: dict[str, str] = {}
    for folder in dirs:
        for path in sorted((ROOT / folder).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                         else [node.module] if isinstance(node, ast.ImportFrom) and node.level == 0 else [])
                for name in names:
                    top = name.split(".")[0]
                    if top not in sys.stdlib_module_names and top != "cocotasks":
                        found.setdefault(top, path.name)
    return found


def distributions_of(modules: dict[str, str]) -> dict[str, str]:
    """Distribution name -> the file importing it (cv2 is opencv-python-headless, PIL pillow, ...)."""
    owners = packages_distributions()
    found: dict[str, str] = {}
    for module, path in modules.items():
        for dist in owners.get(module, [module]):
            found.setdefault(_normal(dist), path)
    return found


def unimported(dependencies: set[str], used: dict[str, str]) -> list[str]:
    """The dependencies no scanned file imports."""
    return sorted(dependencies - set(used))


def test_every_runtime_dependency_is_imported_by_product_code() -> None:
    used = distributions_of(imported_modules(PRODUCT_DIRS))
    assert unimported(declared(), used) == []


def test_every_third_party_import_of_product_code_is_declared() -> None:
    used = distributions_of(imported_modules(PRODUCT_DIRS))
    assert {dist: path for dist, path in used.items() if dist not in declared()} == {}


def test_the_postgres_extra_is_the_driver_sqlalchemy_is_told_to_load() -> None:
    extra = PYPROJECT["project"]["optional-dependencies"]["postgres"]
    assert [_normal(re.match(r"[A-Za-z0-9_.-]+", spec).group()) for spec in extra] == ["psycopg"]
    assert POSTGRES_DIALECT in (ROOT / "annotate" / "db.py").read_text(encoding="utf-8")


def test_import_names_map_to_their_distributions() -> None:
    used = distributions_of({"cv2": "a.py", "PIL": "b.py", "tomli_w": "c.py", "yaml": "d.py"})
    assert used == {"opencv-python-headless": "a.py", "pillow": "b.py", "tomli-w": "c.py", "pyyaml": "d.py"}


def test_a_dependency_nothing_imports_is_caught(tmp_path: Path) -> None:
    (tmp_path / "m.py").write_text("import numpy\nfrom PIL import Image\nfrom . import sibling\nimport os\n")
    used = distributions_of(imported_modules([str(tmp_path)]))
    assert set(used) == {"numpy", "pillow"}
    assert unimported({"numpy", "pillow", "crowd-kit"}, used) == ["crowd-kit"]
