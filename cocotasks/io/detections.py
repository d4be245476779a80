"""COCO detection results: ``[{image_id, category_id, bbox, score}]``."""

from __future__ import annotations

from itertools import chain
from operator import attrgetter
from pathlib import Path

import msgspec
import numpy as np
import pandas as pd

from cocotasks.io.errors import input_error
from cocotasks.io.jsonio import parse_json, read_json_bytes
from cocotasks.io.typed_json import Int64, convert_checked, first_bad, int_column

DETECTION_COLUMNS = ["det_id", "image_id", "category_id", "x", "y", "w", "h", "score"]


class Detection(msgspec.Struct, gc=False):
    """One entry of a COCO results list (other fields, e.g. a mask, are kept by the caller, unread)."""

    image_id: Int64
    category_id: Int64
    bbox: tuple[float, float, float, float]
    score: float


def parse_detections(data: object, path: str | Path) -> pd.DataFrame:
    """Check a parsed results list and return a frame with ``det_id`` = position in the file.

    Entries must be :class:`Detection` s with a score in [0, 1]; the first bad one is the error.
    """
    if not isinstance(data, list):
        raise input_error(path, None, "expected a list of detections")
    dets: list[Detection] = convert_checked(data, list[Detection], path)
    score = np.fromiter(map(attrgetter("score"), dets), np.float64, len(dets))
    i = first_bad(~((score >= 0.0) & (score <= 1.0)))
    if i is not None:
        raise input_error(path, f"[{i}].score", f"expected a number in [0, 1], got {data[i]['score']!r}")
    boxes = np.fromiter(chain.from_iterable(map(attrgetter("bbox"), dets)), np.float64, 4 * len(dets))
    frame = pd.DataFrame({"det_id": np.arange(len(dets), dtype=np.int64), "image_id": int_column(dets, "image_id"),
                          "category_id": int_column(dets, "category_id")})
    frame[["x", "y", "w", "h"]] = boxes.reshape(-1, 4)
    frame["score"] = score
    return frame


def read_detections(path: str | Path) -> pd.DataFrame:
    """Read a COCO results file into a frame (see :func:`parse_detections`)."""
    return load_detections(path)[1]


def load_detections(path: str | Path, data: bytes | None = None) -> tuple[list[dict], pd.DataFrame]:
    """Read a COCO results file once: its entries (e.g. for their masks) and their checked frame; ``data``: the
    file's bytes, when the caller has read them already."""
    entries = parse_json(read_json_bytes(path) if data is None else data, path)
    return entries, parse_detections(entries, path)


def detections_to_results(frame: pd.DataFrame) -> list[dict]:
    """Turn a detections frame back into a COCO results list."""
    return [
        {"image_id": int(r.image_id), "category_id": int(r.category_id),
         "bbox": [float(r.x), float(r.y), float(r.w), float(r.h)], "score": float(r.score)}
        for r in frame.itertuples(index=False)
    ]


def check_detection_images(path: str | Path, dets: pd.DataFrame, test_ids: set[int],
                           train_ids: set[int]) -> str | None:
    """Detections (``dets``, the checked frame of the file at ``path``) must be of the test split: none on
    a train image, at least one on a test image.

    Detections of images outside both splits (a detector run over a whole image set) are ignored; the
    returned note says how many.
    """
    image_ids = dets["image_id"].to_numpy()
    on_test = np.isin(image_ids, list(test_ids))
    on_train = np.isin(image_ids, list(train_ids)) & ~on_test
    if on_train.any():
        i = int(np.flatnonzero(on_train)[0])
        raise input_error(path, f"[{i}].image_id", f"image {int(image_ids[i])} is a train image; "
                          f"give detections of the test images ({int(on_train.sum())} are on train images)")
    if len(dets) and not on_test.any():
        raise input_error(path, "image_id", "no detection is on a test image of the annotations "
                          "(detections of another image set?)")
    outside = int((~on_test).sum())
    if not outside:
        return None
    return (f"{path}: {outside} detections on {len(np.unique(image_ids[~on_test]))} images outside the "
            "test split are ignored")
