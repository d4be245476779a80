"""Per-task COCO results files ``task_{t}_{split}.json`` from scores on a split's candidates.

Each result is ``{image_id, category_id: 1, bbox, score}`` for a candidate of an image in the task's
list, with score = task score × detection score (the detection score is 1 on ground-truth boxes).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cocotasks.atomic import write_json_atomic
from cocotasks.errors import CocoTasksError
from cocotasks.split import SplitData


def prediction_path(directory: str | Path, task: int, split: str) -> Path:
    """Path of the predictions of ``task`` on ``split`` in ``directory``."""
    return Path(directory) / f"task_{task}_{split}.json"


def task_results(data: SplitData, scores: np.ndarray, task: int) -> list[dict]:
    """COCO results of one task: ``scores`` is the (n_objects,) task score of every candidate."""
    rows = np.flatnonzero(data.member[:, data.task_column(task)])
    final = scores[rows].astype(np.float64) * data.scores[rows].astype(np.float64)
    image_ids = data.image_ids[data.image_index[rows]]
    boxes = data.boxes_xywh[rows]
    return [{"image_id": int(i), "category_id": 1, "bbox": [float(v) for v in b], "score": float(s)}
            for i, b, s in zip(image_ids, boxes, final, strict=True)]


def write_predictions(data: SplitData, proba: np.ndarray, directory: str | Path, split: str) -> list[Path]:
    """Write one results file per task of ``data``; ``proba`` is ``(n_objects, len(data.tasks))``."""
    if proba.shape != (data.n_objects, len(data.tasks)):
        raise CocoTasksError(f"scores have shape {proba.shape}, expected {(data.n_objects, len(data.tasks))}")
    if not np.isfinite(proba).all():
        raise CocoTasksError("scores contain NaN or infinite values")
    results = {t: task_results(data, proba[:, k], t) for k, t in enumerate(data.tasks)}
    paths = []
    for task, rows in results.items():
        path = prediction_path(directory, task, split)
        write_json_atomic(path, rows)
        paths.append(path)
    return paths
