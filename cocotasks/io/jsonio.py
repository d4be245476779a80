"""Fast JSON loading with one-line errors for missing or malformed files."""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import orjson

from cocotasks.io.errors import input_error


def load_json(path: str | Path) -> Any:
    """Load a JSON file; a missing, empty or malformed file is a :class:`CocoTasksError`."""
    return parse_json(read_json_bytes(path), path)


def read_json_bytes(path: str | Path) -> bytes:
    """The bytes of a JSON file; a missing file or a folder is a :class:`CocoTasksError`."""
    path = Path(path)
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise input_error(path, None, "file not found") from None
    except IsADirectoryError:
        raise input_error(path, None, "is a directory, expected a JSON file") from None


def parse_json(data: bytes, path: str | Path) -> Any:
    """Parse the bytes read from ``path``; empty or malformed bytes are a :class:`CocoTasksError`."""
    if not data or data.isspace():  # not data.strip(), which would copy a large file
        raise input_error(path, None, "file is empty")
    try:
        with gc_paused():
            return orjson.loads(data)
    except orjson.JSONDecodeError as exc:
        raise input_error(path, None, f"not valid JSON ({exc})") from None


@contextlib.contextmanager
def gc_paused() -> Iterator[None]:
    """Pause Python's cyclic garbage collector while building many small containers.

    Building the millions of dicts and lists of a large JSON file triggers collections that rescan
    every live object; they find nothing (parsed JSON has no cycles) and cost 3-4x the parse itself.
    On the way out the new objects go straight to the oldest generation (freeze, then unfreeze), so
    the first young collection after the pause does not walk them all once more.
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.freeze()
            gc.enable()
            gc.unfreeze()


def require_keys(path: str | Path, where: str, obj: Any, keys: tuple[str, ...]) -> None:
    """Check that ``obj`` is a dict holding every key in ``keys``."""
    if not isinstance(obj, dict):
        raise input_error(path, where, f"expected an object, got {type(obj).__name__}")
    for key in keys:
        if key not in obj:
            raise input_error(path, f"{where}.{key}", "missing field")
