"""The one error type users see: a single line naming the file and the field at fault."""

from __future__ import annotations

from pathlib import Path


class CocoTasksError(Exception):
    """A problem with user input; the CLI prints it as one line and exits with status 2."""


def input_error(path: str | Path, field: str | None, problem: str) -> CocoTasksError:
    """Build an error that says which file and field are wrong, e.g. ``a.json: annotations[3].bbox: ...``."""
    where = f"{path}: {field}" if field else f"{path}"
    return CocoTasksError(f"{where}: {problem}")
