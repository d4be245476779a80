"""Per-task COCO results ``task_{t}_{split}.json``: where they live, and how candidates' scores become them.

Each result is ``{image_id, category_id: 1, bbox, score}`` (plus ``segmentation`` with
:func:`with_masks`) for a candidate of an image in the task's list, with score = task score ×
detection score (the detection score is 1 on ground-truth boxes), or the task score alone where it is
already the final confidence (the ranker's rank score).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pycocotools import mask as mask_utils

from cocotasks.io.atomic import write_json_atomic
from cocotasks.io.errors import CocoTasksError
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


def object_masks(data: SplitData, task_data: dict[int, dict]) -> list[dict]:
    """Each ground-truth candidate's mask as compressed RLE (``{"size": [h, w], "counts": str}``), in
    ``data``'s order, from ``task_data`` (the split's task files, as
    :func:`~cocotasks.io.objects.read_split` reads them)."""
    masks: dict[int, dict] = {}
    for task in data.tasks:
        sizes = {img["id"]: (img["height"], img["width"]) for img in task_data[task]["images"]}
        for ann in task_data[task]["annotations"]:
            if ann["id"] not in masks:
                masks[ann["id"]] = _compressed_rle(ann["segmentation"], *sizes[ann["image_id"]])
    return [masks[int(i)] for i in data.object_ids]


def detection_masks(data: SplitData, detections: list[dict]) -> list[dict | None]:
    """Each detection candidate's own ``segmentation``, in ``data``'s order, as ``detections`` (the entries
    of its results file) gives it; None where it has none."""
    return [detections[int(i)].get("segmentation") for i in data.object_ids]


def _compressed_rle(segmentation: list | dict, height: int, width: int) -> dict:
    if isinstance(segmentation, dict) and isinstance(segmentation.get("counts"), str):
        return segmentation
    encoded = mask_utils.frPyObjects(segmentation, height, width)
    rle = mask_utils.merge(encoded) if isinstance(encoded, list) else encoded
    return {"size": [int(v) for v in rle["size"]], "counts": rle["counts"].decode("ascii")}


def with_masks(results: dict[int, list[dict]], data: SplitData, masks: list[dict | None]) -> dict[int, list[dict]]:
    """``results`` (as :func:`results_by_task` orders them) with each candidate's ``segmentation``;
    unchanged when no candidate has a mask."""
    if all(m is None for m in masks):
        return results
    out = {}
    for task, rows in results.items():
        candidates = np.flatnonzero(data.member[:, data.task_column(task)])
        out[task] = [{**r, "segmentation": masks[c]} if masks[c] is not None else r
                     for r, c in zip(rows, candidates, strict=True)]
    return out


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
