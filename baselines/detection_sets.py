"""``--detections [NAME=]FILE`` of the benchmark: one unnamed detections file, or several named sets."""

from __future__ import annotations

import re
from pathlib import Path

from cocotasks.io.errors import CocoTasksError

SET_NAME = re.compile(r"^[A-Za-z0-9_]+$")


def parse_named_files(text: str, option: str) -> tuple[str, str]:
    """``"yolo=dets.json"`` -> ``("yolo", "dets.json")``; anything else is a one-line error naming ``option``."""
    name, sep, path = text.partition("=")
    if not sep or not SET_NAME.match(name) or not path:
        raise CocoTasksError(f"{option}: expected NAME=FILE (NAME of letters, digits, _), got {text!r}")
    return name, path


def parse_detection_sets(texts: tuple[str, ...] | list[str]) -> str | dict[str, str] | None:
    """The ``--detections`` values: None, one file (``FILE``), or ``{name: file}`` (each ``NAME=FILE``)."""
    if not texts:
        return None
    if len(texts) == 1 and ("=" not in texts[0] or Path(texts[0]).is_file()):
        return texts[0]
    sets = dict(parse_named_files(text, "--detections") for text in texts)
    if len(sets) < len(texts):
        raise CocoTasksError("--detections: each set needs its own NAME")
    return sets
