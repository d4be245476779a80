"""Typed msgspec scans of JSON bytes, the fast way of the readers that fall back to a full parse.

A reader decodes a file with its own msgspec decoder and builds its columns from the decoded rows;
when the bytes do not fit the decoder's types or an integer does not fit in 64 bits, the scan gives
None and the reader parses the file in full, with checks that name the first bad entry.
"""

from __future__ import annotations

import mmap
from collections.abc import Callable, Sequence
from operator import attrgetter
from typing import Any, TypeVar

import msgspec
import numpy as np

from cocotasks.io.jsonio import gc_paused

T = TypeVar("T")


def typed_scan(decoder: msgspec.json.Decoder, data: bytes | mmap.mmap, build: Callable[[Any], T]) -> T | None:
    """``build`` of the document ``decoder`` makes of ``data``; None when the bytes are malformed JSON,
    do not fit the decoder's types (msgspec.ValidationError) or hold an integer beyond 64 bits."""
    try:
        with gc_paused():
            doc = decoder.decode(data)
        return build(doc)
    except (msgspec.DecodeError, OverflowError):
        return None


def int_column(rows: Sequence, field: str) -> np.ndarray:
    """``field`` of every decoded struct in ``rows`` as int64 (OverflowError beyond 64 bits)."""
    return np.fromiter(map(attrgetter(field), rows), np.int64, len(rows))
