"""COCO detection results: ``[{image_id, category_id, bbox, score}]``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from cocotasks.io.errors import input_error
from cocotasks.io.jsonio import load_json, require_keys

DETECTION_COLUMNS = ["det_id", "image_id", "category_id", "x", "y", "w", "h", "score"]


def parse_detections(data: object, path: str | Path) -> pd.DataFrame:
    """Check a results list and return a frame with ``det_id`` = position in the file."""
    if not isinstance(data, list):
        raise input_error(path, None, "expected a list of detections")
    rows = []
    for i, det in enumerate(data):
        where = f"[{i}]"
        require_keys(path, where, det, ("image_id", "category_id", "bbox", "score"))
        bbox = det["bbox"]
        if not isinstance(bbox, list) or len(bbox) != 4:
            raise input_error(path, f"{where}.bbox", "expected [x, y, width, height]")
        score = det["score"]
        if not isinstance(score, int | float) or not 0.0 <= score <= 1.0:
            raise input_error(path, f"{where}.score", f"expected a number in [0, 1], got {score!r}")
        rows.append((i, det["image_id"], det["category_id"], *bbox, score))
    frame = pd.DataFrame(rows, columns=DETECTION_COLUMNS)
    return frame.astype({"det_id": np.int64, "image_id": np.int64, "category_id": np.int64,
                         "x": np.float64, "y": np.float64, "w": np.float64, "h": np.float64,
                         "score": np.float64})


def read_detections(path: str | Path) -> pd.DataFrame:
    """Read a COCO results file into a frame (see :func:`parse_detections`)."""
    return load_detections(path)[1]


def load_detections(path: str | Path) -> tuple[list[dict], pd.DataFrame]:
    """Read a COCO results file once: its entries (e.g. for their masks) and their checked frame."""
    entries = load_json(path)
    return entries, parse_detections(entries, path)


def detections_to_results(frame: pd.DataFrame) -> list[dict]:
    """Turn a detections frame back into a COCO results list."""
    return [
        {"image_id": int(r.image_id), "category_id": int(r.category_id),
         "bbox": [float(r.x), float(r.y), float(r.w), float(r.h)], "score": float(r.score)}
        for r in frame.itertuples(index=False)
    ]
