"""Raw annotator votes: ``{task: {image_id: {annotator: {ann_id: 0|1}}}}`` (the released shape)."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from itertools import chain
from pathlib import Path
from typing import Literal, TypeVar

import msgspec
import numpy as np
import pandas as pd

from cocotasks.io.atomic import write_json_atomic
from cocotasks.io.errors import input_error
from cocotasks.io.jsonio import gc_paused, parse_json, read_json_bytes
from cocotasks.io.typed_json import typed_scan

Votes = dict[int, dict[int, dict[str, dict[int, int]]]]
T = TypeVar("T")
VOTE_COLUMNS = ["task", "image_id", "annotator", "ann_id", "vote"]
_TYPED_VOTES = msgspec.json.Decoder(dict[int, dict[int, dict[str, dict[int, Literal[0, 1]]]]])


def _groups(data: object, path: str | Path) -> Iterator[tuple[int, int, str, dict]]:
    """Each annotator's votes on one image, ``(task, image_id, annotator, {ann_id: vote})``, shape-checked."""
    if not isinstance(data, dict):
        raise input_error(path, None, "expected {task: {image_id: {annotator: {ann_id: 0|1}}}}")
    for task, images in data.items():
        t = _as_int(path, f"{task}", task)
        if not isinstance(images, dict):
            raise input_error(path, f"{task}", "expected {image_id: {annotator: votes}}")
        for image, annotators in images.items():
            i = _as_int(path, f"{task}.{image}", image)
            if not isinstance(annotators, dict):
                raise input_error(path, f"{task}.{image}", "expected {annotator: votes}")
            for annotator, votes in annotators.items():
                if not isinstance(votes, dict):
                    raise input_error(path, f"{task}.{image}.{annotator}", "expected {ann_id: 0|1}")
                yield t, i, str(annotator), votes


def _check_vote(path: str | Path, where: str, ann: object, vote: object) -> tuple[int, int]:
    if vote not in (0, 1) or isinstance(vote, float):
        raise input_error(path, f"{where}.{ann}", f"vote must be 0 or 1, got {vote!r}")
    return _as_int(path, f"{where}.{ann}", ann), int(vote)


def parse_votes(data: object, path: str | Path) -> Votes:
    """Normalise keys to ints (tasks, images, objects) and strings (annotators); values must be 0/1."""
    out: Votes = {}
    for t, i, annotator, votes in _groups(data, path):
        where = f"{t}.{i}.{annotator}"
        parsed = dict(_check_vote(path, where, ann, vote) for ann, vote in votes.items())
        out.setdefault(t, {}).setdefault(i, {})[annotator] = parsed
    return out


def _as_int(path: str | Path, where: str, key: object) -> int:
    try:
        return int(key)
    except (TypeError, ValueError):
        raise input_error(path, where, f"expected an integer id, got {key!r}") from None


def read_votes(path: str | Path) -> Votes:
    """Read a raw-votes file (msgspec's typed decoding when it accepts the file, else :func:`parse_votes`)."""
    data = read_json_bytes(path)
    typed = _decode_typed(data)
    return typed if typed is not None else parse_votes(parse_json(data, path), path)


def write_votes(path: str | Path, votes: Votes) -> None:
    """Write raw votes atomically in the released shape (string keys)."""
    doc = {
        str(t): {str(i): {a: {str(k): v for k, v in vs.items()} for a, vs in ann.items()} for i, ann in imgs.items()}
        for t, imgs in votes.items()
    }
    write_json_atomic(path, doc)


def votes_frame(votes: object, path: str | Path = "votes") -> pd.DataFrame:
    """One row per vote (see :func:`votes_table`) from parsed :data:`Votes` or the raw JSON document,
    checked as :func:`parse_votes` checks."""
    return votes_table([vote_columns(votes, path)])


@dataclass(frozen=True)
class VoteColumns:
    """One file's votes as arrays in file order: per (task, image, annotator) group its keys and its
    number of votes (``size``), per vote its object and its value. ``distinct``: no group is known to
    hold an object twice (msgspec's int keys are distinct; ``"5"`` and ``"05"`` are not)."""

    task: np.ndarray
    image_id: np.ndarray
    annotator: np.ndarray
    size: np.ndarray
    ann_id: np.ndarray
    vote: np.ndarray
    distinct: bool


def read_vote_columns(path: str | Path) -> VoteColumns:
    """Read a raw-votes file into :class:`VoteColumns`, checked as :func:`parse_votes` checks.

    msgspec decodes and type-checks the file in one pass; a file it refuses (a non-canonical id such
    as ``"05"``, a vote ``true``, a bad entry) goes the per-item way, :func:`vote_columns`, which
    accepts what :func:`parse_votes` accepts and names the first bad entry.
    """
    data = read_json_bytes(path)
    columns = _decode_typed(data, _typed_columns)  # None also for an id beyond int64: the per-item way decides
    return columns if columns is not None else vote_columns(parse_json(data, path), path)


def _decode_typed(data: bytes, build: Callable[[Votes], T] = lambda votes: votes) -> T | None:
    """``build`` of the votes with int keys and 0/1 values when msgspec accepts the bytes as such, else
    None (see :func:`~cocotasks.io.typed_json.typed_scan`).

    A key ``"-0"`` next to ``"0"`` would be one key here but two for :func:`parse_votes` (which then
    reports the vote twice), so any ``"-0`` sends the file the per-item way.
    """
    return None if b'"-0' in data else typed_scan(_TYPED_VOTES, data, build)


def _typed_columns(votes: Votes) -> VoteColumns:
    """Columns of votes whose keys and values msgspec has converted and checked."""
    per_task, image_ids, per_image, annotators, groups = [], [], [], [], []
    for images in votes.values():
        per_task.append(len(images))
        image_ids.extend(images)
        for by_annotator in images.values():
            per_image.append(len(by_annotator))
            annotators.extend(by_annotator)
            groups.extend(by_annotator.values())
    size = _sizes(groups)
    total = int(size.sum())
    ann = np.fromiter(chain.from_iterable(groups), np.int64, total)
    vote = np.fromiter(chain.from_iterable(map(dict.values, groups)), np.int8, total)
    task = np.repeat(np.fromiter(votes, np.int64, len(votes)), per_task)
    return _assemble(task, np.fromiter(image_ids, np.int64, len(image_ids)), per_image, annotators, size, ann,
                     vote, distinct=True)


def vote_columns(votes: object, path: str | Path = "votes") -> VoteColumns:
    """:class:`VoteColumns` from parsed :data:`Votes` or the raw JSON document, checked per item.

    One walk over the (task, image, annotator) groups checks the shape and collects them; ids and
    votes are then converted in bulk, and only a failed bulk conversion goes back to find the
    offending entry.
    """
    tasks, images, annotators, groups = [], [], [], []
    with gc_paused():
        for t, i, annotator, group in _groups(votes, path):
            tasks.append(t)
            images.append(i)
            annotators.append(annotator)
            groups.append(group)
    size = _sizes(groups)
    total = int(size.sum())
    try:
        ann = np.fromiter(map(int, chain.from_iterable(groups)), np.int64, total)
        vote = np.asarray(list(chain.from_iterable(map(dict.values, groups))))
        valid = not total or (vote.dtype.kind in "biu" and bool(np.isin(vote, (0, 1)).all()))
    except (TypeError, ValueError, OverflowError):
        valid = False
    if not valid:
        _raise_first_bad_vote(votes, path)
    return _assemble(np.asarray(tasks, dtype=np.int64), np.asarray(images, dtype=np.int64), 1, annotators, size,
                     ann, vote.astype(np.int8), distinct=False)


def _sizes(groups: list[dict]) -> np.ndarray:
    return np.fromiter(map(len, groups), np.int64, len(groups))


def _assemble(task: np.ndarray, image_id: np.ndarray, per_key: list[int] | int, annotators: list[str],
              size: np.ndarray, ann: np.ndarray, vote: np.ndarray, distinct: bool) -> VoteColumns:
    """Per-group columns from (``task``, ``image_id``) keys each covering ``per_key`` consecutive groups."""
    return VoteColumns(np.repeat(task, per_key), np.repeat(image_id, per_key), np.array(annotators, dtype=object),
                       size, ann, vote, distinct)


def votes_table(parts: Sequence[VoteColumns]) -> pd.DataFrame:
    """One row per vote of ``parts`` in order: ``task, image_id, annotator`` (categorical, annotators in
    order of first appearance), ``ann_id, vote``."""
    size = np.concatenate([p.size for p in parts])
    group = np.repeat(np.arange(len(size)), size)  # each vote's group
    codes, names = pd.factorize(np.concatenate([p.annotator for p in parts]))

    def per_vote(column: str) -> np.ndarray:
        return np.concatenate([getattr(p, column) for p in parts])[group]

    return pd.DataFrame({
        "task": per_vote("task"),
        "image_id": per_vote("image_id"),
        "annotator": pd.Categorical.from_codes(codes[group], categories=pd.Index(names, dtype=object)),
        "ann_id": np.concatenate([p.ann_id for p in parts]),
        "vote": np.concatenate([p.vote for p in parts]),
    }, columns=VOTE_COLUMNS, copy=False)  # fresh arrays: no copy into one block


def _raise_first_bad_vote(votes: object, path: str | Path) -> None:
    for t, i, annotator, group in _groups(votes, path):
        for ann, vote in group.items():
            _check_vote(path, f"{t}.{i}.{annotator}", ann, vote)
    raise AssertionError("bulk vote conversion failed on valid votes")  # pragma: no cover
