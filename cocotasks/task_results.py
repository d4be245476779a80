"""Per-task COCO results ``task_{t}_{split}.json``: where they live, and what they hold.

:func:`task_results` alone decides what a results file holds, for ``cocotasks predict``, the benchmark
and ``predict_results``: the candidates of the task's images whose confidence is above 0 (a candidate
scored 0 is one the method ruled out), with confidence = task score × detection score (1 on
ground-truth boxes) or the task score alone where it is final (the ranker's rank score), and each
candidate's mask where it has one. See ``docs/predictions.md`` for why.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cocotasks.io.atomic import write_json_atomic
from cocotasks.io.errors import CocoTasksError
from cocotasks.split import SplitData


def prediction_path(directory: str | Path, task: int, split: str) -> Path:
    """Path of the predictions of ``task`` on ``split`` in ``directory``."""
    return Path(directory) / f"task_{task}_{split}.json"


def task_results(data: SplitData, scores: np.ndarray, task: int, final: bool = False) -> list[dict]:
    """The results file of one task (see the module): ``scores`` is the (n_objects,) task score of every
    candidate, multiplied by the detection score unless ``final``."""
    rows = np.flatnonzero(data.member[:, data.task_column(task)])
    confidence = scores[rows].astype(np.float64) * (1.0 if final else data.scores[rows].astype(np.float64))
    rows, confidence = rows[confidence > 0], confidence[confidence > 0]
    masks = data.masks
    results = []
    for row, score in zip(rows.tolist(), confidence.tolist(), strict=True):
        result = {"image_id": int(data.image_ids[data.image_index[row]]), "category_id": 1,
                  "bbox": data.boxes_xywh[row].tolist(), "score": score}
        if masks[row] is not None:
            result["segmentation"] = masks[row]
        results.append(result)
    return results


def results_by_task(data: SplitData, scores: np.ndarray, final: bool = False) -> dict[int, list[dict]]:
    """The results of every task of ``data`` (see :func:`task_results`); ``scores`` is
    ``(n_objects, len(data.tasks))``."""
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
