"""Typed msgspec decoding: a format's one definition, and the one-line error naming the first bad field.

Each format declares its fields once as msgspec structs. :func:`decode_checked` decodes a file's bytes
against them (and :func:`convert_checked` a document already in memory); a value of the wrong type,
a missing field or an integer beyond 64 bits is a :class:`~cocotasks.io.errors.CocoTasksError` naming
the file and the field as msgspec located it, e.g. ``t.json: annotations[3].bbox: Expected `array` of
length 4``. The rules across rows (unique ids, known images, boxes in their image) then run on whole
columns, with :func:`first_bad` naming the first failing row.
"""

from __future__ import annotations

import mmap
import re
from collections.abc import Callable, Sequence
from operator import attrgetter
from pathlib import Path
from typing import Annotated, Any, TypeVar

import msgspec
import numpy as np

from cocotasks.io.errors import CocoTasksError, input_error
from cocotasks.io.jsonio import gc_paused

T = TypeVar("T")
Int64 = Annotated[int, msgspec.Meta(ge=-(2**63), le=2**63 - 1)]  # an id that fits an int64 column
_LOCATED = re.compile(r"^(?P<problem>.*?)(?: - at `\$(?P<where>[^`]*)`)?$", re.DOTALL)
_MISSING = re.compile(r"^Object missing required field `(?P<field>[^`]*)`$")


def typed_scan(decoder: msgspec.json.Decoder, data: bytes | mmap.mmap, build: Callable[[Any], T]) -> T | None:
    """``build`` of the document ``decoder`` makes of ``data``; None when the bytes are malformed JSON,
    do not fit the decoder's types (msgspec.ValidationError) or hold an integer beyond 64 bits."""
    try:
        with gc_paused():
            doc = decoder.decode(data)
        return build(doc)
    except (msgspec.DecodeError, OverflowError):
        return None


def decode_checked(decoder: msgspec.json.Decoder, data: bytes | mmap.mmap, path: str | Path) -> Any:
    """The document ``decoder`` makes of the bytes read from ``path``; empty or malformed bytes, or a
    value off the decoder's types, are a one-line error naming the file and the field."""
    if isinstance(data, bytes) and (not data or data.isspace()):  # a mapped file: its opener checks
        raise input_error(path, None, "file is empty")
    try:
        with gc_paused():
            return decoder.decode(data)
    except msgspec.ValidationError as exc:
        raise located_error(path, exc) from None
    except msgspec.DecodeError as exc:
        raise input_error(path, None, f"not valid JSON ({exc})") from None


def convert_checked(doc: object, kind: Any, path: str | Path) -> Any:
    """``doc`` (parsed JSON) as the typed ``kind``; a value off its types is an error naming the field."""
    try:
        return msgspec.convert(doc, kind)
    except msgspec.ValidationError as exc:
        raise located_error(path, exc) from None


def located_error(path: str | Path, exc: msgspec.ValidationError) -> CocoTasksError:
    """msgspec's ``problem - at `$.a[3].b``` as ``path: a[3].b: problem`` (a missing field named as one)."""
    match = _LOCATED.match(str(exc))
    problem, where = match["problem"], (match["where"] or "").lstrip(".")
    missing = _MISSING.match(problem)
    if missing:
        where, problem = f"{where}.{missing['field']}".lstrip("."), "missing field"
    return input_error(path, where or None, problem)


def int_column(rows: Sequence, field: str) -> np.ndarray:
    """``field`` of every decoded struct in ``rows`` as int64 (OverflowError beyond 64 bits)."""
    return np.fromiter(map(attrgetter(field), rows), np.int64, len(rows))


def first_bad(bad: np.ndarray) -> int | None:
    """Index of the first True of a boolean column, None when there is none."""
    hits = np.flatnonzero(bad)
    return int(hits[0]) if hits.size else None


def first_repeat(values: np.ndarray) -> int | None:
    """Index of the first row whose value an earlier row already holds, None when all are distinct."""
    order = np.argsort(values, kind="stable")
    ordered = values[order]
    repeats = order[1:][ordered[1:] == ordered[:-1]]
    return int(repeats.min()) if repeats.size else None


def positions(known: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each of ``values``: its row in ``known`` (distinct values) and whether it is there at all."""
    if not known.size:
        return np.zeros(values.shape, np.int64), np.zeros(values.shape, bool)
    order = np.argsort(known, kind="stable")
    at = order[np.searchsorted(known[order], values).clip(0, known.size - 1)]  # a sorted copy: no sorter's jumps
    return at, known[at] == values
