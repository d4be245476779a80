"""Raw annotator votes: ``{task: {image_id: {annotator: {ann_id: 0|1}}}}`` (the released shape)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from cocotasks.atomic import write_json_atomic
from cocotasks.errors import input_error
from cocotasks.io.jsonio import load_json

Votes = dict[int, dict[int, dict[str, dict[int, int]]]]


def parse_votes(data: object, path: str | Path) -> Votes:
    """Normalise keys to ints (tasks, images, objects) and strings (annotators); values must be 0/1."""
    if not isinstance(data, dict):
        raise input_error(path, None, "expected {task: {image_id: {annotator: {ann_id: 0|1}}}}")
    out: Votes = {}
    for task, images in data.items():
        t = _as_int(path, f"{task}", task)
        if not isinstance(images, dict):
            raise input_error(path, f"{task}", "expected {image_id: {annotator: votes}}")
        for image, annotators in images.items():
            i = _as_int(path, f"{task}.{image}", image)
            if not isinstance(annotators, dict):
                raise input_error(path, f"{task}.{image}", "expected {annotator: votes}")
            for annotator, votes in annotators.items():
                where = f"{task}.{image}.{annotator}"
                if not isinstance(votes, dict):
                    raise input_error(path, where, "expected {ann_id: 0|1}")
                parsed = {}
                for ann, vote in votes.items():
                    if vote not in (0, 1) or isinstance(vote, float):
                        raise input_error(path, f"{where}.{ann}", f"vote must be 0 or 1, got {vote!r}")
                    parsed[_as_int(path, f"{where}.{ann}", ann)] = int(vote)
                out.setdefault(t, {}).setdefault(i, {})[str(annotator)] = parsed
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


def votes_frame(votes: Votes) -> pd.DataFrame:
    """One row per vote: ``task, image_id, annotator, ann_id, vote``."""
    # columns built per (task, image, annotator) and repeated: millions of votes in a second or two
    groups, sizes, ann_ids, values = [], [], [], []
    for t, imgs in votes.items():
        for i, anns in imgs.items():
            for a, vs in anns.items():
                groups.append((t, i, a))
                sizes.append(len(vs))
                ann_ids.extend(vs.keys())
                values.extend(vs.values())
    keys = np.array(groups, dtype=object).reshape(-1, 3)
    sizes = np.asarray(sizes, dtype=np.int64)
    return pd.DataFrame({
        "task": np.repeat(keys[:, 0].astype(np.int64), sizes),
        "image_id": np.repeat(keys[:, 1].astype(np.int64), sizes),
        "annotator": np.repeat(keys[:, 2], sizes),
        "ann_id": np.asarray(ann_ids, dtype=np.int64),
        "vote": np.asarray(values, dtype=np.int8),
    })
