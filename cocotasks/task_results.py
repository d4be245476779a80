"""Per-task COCO results ``task_{t}_{split}.json``: where they live, and how candidates' scores become them.

Each result is ``{image_id, category_id: 1, bbox, score}`` for a candidate of an image in the task's
list, with score = task score × detection score (the detection score is 1 on ground-truth boxes), or
the task score alone where it is already the final confidence (the ranker's rank score).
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


def task_results(data: SplitData, scores: np.ndarray, task: int, final: bool = False) -> list[dict]:
    """COCO results of one task: ``scores`` is the (n_objects,) task score of every candidate,
    multiplied by the detection score unless ``final``."""
    rows = np.flatnonzero(data.member[:, data.task_column(task)])
    confidence = scores[rows].astype(np.float64) * (1.0 if final else data.scores[rows].astype(np.float64))
    image_ids = data.image_ids[data.image_index[rows]]
    boxes = data.boxes_xywh[rows]
    return [{"image_id": int(i), "category_id": 1, "bbox": [float(v) for v in b], "score": float(s)}
            for i, b, s in zip(image_ids, boxes, confidence, strict=True)]


def results_by_task(data: SplitData, scores: np.ndarray, final: bool = False) -> dict[int, list[dict]]:
    """COCO results of every task of ``data``; ``scores`` is ``(n_objects, len(data.tasks))`` (``final``:
    already the final confidence, see :func:`task_results`)."""
    if scores.shape != (data.n_objects, len(data.tasks)):
        raise CocoTasksError(f"scores have shape {scores.shape}, expected {(data.n_objects, len(data.tasks))}")
    if not np.isfinite(scores).all():
        raise CocoTasksError("scores contain NaN or infinite values")
    return {t: task_results(data, scores[:, k], t, final) for k, t in enumerate(data.tasks)}


def write_results(results: dict[int, list[dict]], directory: str | Path, split: str) -> list[Path]:
    """Write one results file per task, ``directory/task_{t}_{split}.json``; returns their paths."""
    paths = []
    for task, rows in results.items():
        path = prediction_path(directory, task, split)
        write_json_atomic(path, rows)
        paths.append(path)
    return paths
