"""Raw annotator votes: ``{task: {image_id: {annotator: {ann_id: 0|1}}}}`` (the released shape)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd

from cocotasks.atomic import write_json_atomic
from cocotasks.errors import input_error
from cocotasks.io.jsonio import gc_paused, load_json

Votes = dict[int, dict[int, dict[str, dict[int, int]]]]
VOTE_COLUMNS = ["task", "image_id", "annotator", "ann_id", "vote"]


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
    """Read a raw-votes file."""
    return parse_votes(load_json(path), path)


def write_votes(path: str | Path, votes: Votes) -> None:
    """Write raw votes atomically in the released shape (string keys)."""
    doc = {
        str(t): {str(i): {a: {str(k): v for k, v in vs.items()} for a, vs in ann.items()} for i, ann in imgs.items()}
        for t, imgs in votes.items()
    }
    write_json_atomic(path, doc)


def read_votes_frame(path: str | Path) -> pd.DataFrame:
    """Read a raw-votes file straight into one row per vote (see :func:`votes_frame`)."""
    return votes_frame(load_json(path), path)


def votes_frame(votes: object, path: str | Path = "votes") -> pd.DataFrame:
    """One row per vote, ``task, image_id, annotator`` (categorical), ``ann_id, vote``, checked as
    :func:`parse_votes` checks, from parsed :data:`Votes` or the raw JSON document.

    One walk over the (task, image, annotator) groups collects flat lists; ids and votes are then
    converted in bulk, and only a failed bulk conversion goes back to find the offending entry.
    """
    tasks, images, annotators, sizes, ann_ids, values = [], [], [], [], [], []
    with gc_paused():
        for t, i, annotator, group in _groups(votes, path):
            tasks.append(t)
            images.append(i)
            annotators.append(annotator)
            sizes.append(len(group))
            ann_ids.extend(group.keys())
            values.extend(group.values())
    sizes = np.asarray(sizes, dtype=np.int64)
    try:
        ann = np.fromiter(map(int, ann_ids), np.int64, len(ann_ids))
        vote = np.asarray(values)
        valid = not values or (vote.dtype.kind in "biu" and bool(np.isin(vote, (0, 1)).all()))
    except (TypeError, ValueError, OverflowError):
        valid = False
    if not valid:
        _raise_first_bad_vote(votes, path)
    codes, names = pd.factorize(np.asarray(annotators, dtype=object))
    return pd.DataFrame({
        "task": np.repeat(np.asarray(tasks, dtype=np.int64), sizes),
        "image_id": np.repeat(np.asarray(images, dtype=np.int64), sizes),
        "annotator": pd.Categorical.from_codes(np.repeat(codes, sizes), categories=pd.Index(names, dtype=object)),
        "ann_id": ann,
        "vote": vote.astype(np.int8),
    }, columns=VOTE_COLUMNS)


def _raise_first_bad_vote(votes: object, path: str | Path) -> None:
    for t, i, annotator, group in _groups(votes, path):
        for ann, vote in group.items():
            _check_vote(path, f"{t}.{i}.{annotator}", ann, vote)
    raise AssertionError("bulk vote conversion failed on valid votes")  # pragma: no cover
