"""AP@0.5 of task predictions against preferred objects, with pycocotools' COCOeval (SPEC §5)."""

from __future__ import annotations

import contextlib
import io
import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

from cocotasks.catalogue import Catalogue, load_catalogue
from cocotasks.io.detections import parse_detections
from cocotasks.io.errors import input_error
from cocotasks.io.jsonio import load_json
from cocotasks.io.task_files import find_task_files, read_task_file
from cocotasks.task_results import prediction_path

PREFERRED = 1
EVALUATION_COLUMNS = ["task", "name", "ap50", "mask_ap50", "images", "preferred"]


def coco_from_dict(data: dict) -> COCO:
    """A pycocotools COCO index over an in-memory dataset, without its console chatter."""
    coco = COCO()
    coco.dataset = data
    with contextlib.redirect_stdout(io.StringIO()):
        coco.createIndex()
    return coco


def _quiet_evaluator(gt: dict, results: list[dict], iou_type: str) -> COCOeval:
    """A COCOeval of ``results`` against ``gt`` (the caller's dicts left untouched; loadRes edits them)."""
    coco_gt = coco_from_dict(gt)
    with contextlib.redirect_stdout(io.StringIO()):
        coco_dt = coco_gt.loadRes([dict(r) for r in results])
    return COCOeval(coco_gt, coco_dt, iou_type)


def coco_eval_stats(
    gt: dict, results: list[dict], iou_type: str = "bbox", cat_ids: list[int] | None = None
) -> np.ndarray:
    """The 12 COCOeval summary figures (pycocotools order) of ``results`` against ``gt``."""
    evaluator = _quiet_evaluator(gt, results, iou_type)
    if cat_ids is not None:
        evaluator.params.catIds = cat_ids
    with contextlib.redirect_stdout(io.StringIO()):
        evaluator.evaluate()
        evaluator.accumulate()
        evaluator.summarize()
    return np.asarray(evaluator.stats)


def check_results(results: object, image_ids: set[int], path: str | Path) -> list[dict]:
    """Check a task-results list (the fields of a COCO results file) and that its images are in the ground truth."""
    frame = parse_detections(results, path)
    unknown = ~frame["image_id"].isin(image_ids)
    if unknown.any():
        i = int(frame.index[unknown][0])
        raise input_error(path, f"[{i}].image_id", f"image {frame['image_id'].iloc[i]} is not in the ground truth")
    return results


def _evaluated_at_50(gt: dict, results: list[dict], cat_id: int, iou_type: str = "bbox") -> COCOeval:
    """COCOeval per image for ``cat_id`` at IoU 0.5 only, all areas, 100 detections (as ``stats[1]``)."""
    evaluator = _quiet_evaluator(gt, results, iou_type)
    params = evaluator.params
    params.catIds, params.iouThrs, params.maxDets = [cat_id], np.array([0.5]), [100]
    params.areaRng, params.areaRngLbl = params.areaRng[:1], params.areaRngLbl[:1]
    with contextlib.redirect_stdout(io.StringIO()):
        evaluator.evaluate()
    return evaluator


def ap50(gt: dict, results: list[dict], cat_id: int = PREFERRED, iou_type: str = "bbox") -> float:
    """COCOeval's ``stats[1]`` (AP at IoU 0.5, all areas, 100 detections) of one category; ``iou_type``
    ``"segm"`` compares the results' ``segmentation`` (RLE or polygons) with the objects' masks.

    Only that threshold, area range and detection limit are evaluated (about 5x faster than the full
    summary); each is computed independently in COCOeval, so the figure is the same.
    """
    evaluator = _evaluated_at_50(gt, results, cat_id, iou_type)
    with contextlib.redirect_stdout(io.StringIO()):
        evaluator.accumulate()
    precision = evaluator.eval["precision"][0, :, 0, 0, 0]
    precision = precision[precision > -1]
    return float(precision.mean()) if precision.size else -1.0


def match_results(gt: dict, results: list[dict], cat_id: int = PREFERRED) -> pd.DataFrame:
    """How the evaluator (COCOeval at IoU 0.5, all areas, 100 per image) matched each result of ``cat_id``.

    One row per entry of ``results`` (``result`` = its position): ``image_id``, ``score``, ``outcome``
    (``tp`` matched to a preferred object, ``fp``, ``ignored`` matched to a crowd region, ``unevaluated``
    beyond an image's 100 best, ``other category``) and ``ann_id`` of the matched object (-1 when none). Matching is
    greedy by score per image, so a result's outcome depends only on the better-scored results.
    """
    frame = pd.DataFrame({"result": np.arange(len(results), dtype=np.int64),
                          "image_id": np.array([r["image_id"] for r in results], dtype=np.int64),
                          "score": np.array([r["score"] for r in results], dtype=np.float64),
                          "outcome": "unevaluated", "ann_id": np.int64(-1)})
    wanted = [i for i, r in enumerate(results) if r["category_id"] == cat_id]
    frame.loc[~frame.index.isin(wanted), "outcome"] = "other category"
    if not wanted:
        return frame
    evaluator = _evaluated_at_50(gt, [results[i] for i in wanted], cat_id)
    for image in filter(None, evaluator.evalImgs):
        rows = np.asarray(wanted)[np.asarray(image["dtIds"], dtype=np.int64) - 1]  # loadRes numbers results 1..n
        matched = np.asarray(image["dtMatches"][0], dtype=np.int64)
        ignored = np.asarray(image["dtIgnore"][0], dtype=bool)
        frame.loc[rows, "outcome"] = np.where(ignored, "ignored", np.where(matched > 0, "tp", "fp"))
        frame.loc[rows, "ann_id"] = np.where(matched > 0, matched, -1)
    return frame


def evaluate_task(gt: dict, results: list[dict], iou_type: str = "bbox") -> float | None:
    """AP@0.5 (COCOeval ``stats[1]``, category 1; box or, with ``"segm"``, mask) or None when ``gt``
    has no preferred object."""
    if not any(a["category_id"] == PREFERRED for a in gt["annotations"]):
        return None
    preferred_results = [r for r in results if r["category_id"] == PREFERRED]
    if not preferred_results:
        return 0.0
    return ap50(gt, preferred_results, iou_type=iou_type)


def evaluate_results(ground_truth: dict[int, dict], results: dict[int, list[dict]],
                     iou_type: str = "bbox") -> dict[int, float | None]:
    """AP@0.5 per task of ``ground_truth`` (a split's task files) of ``results`` (per task, as
    :func:`~cocotasks.task_results.results_by_task` gives them), boxes or ``"segm"`` masks."""
    return {t: evaluate_task(gt, results.get(t, []), iou_type) for t, gt in ground_truth.items()}


def mean_ap(values: Iterable[float | None]) -> float | None:
    """The mean of the tasks that have an AP (None and NaN left out), None when none has: the one mean
    of ``cocotasks evaluate`` and the benchmark."""
    scored = [v for v in values if v is not None and not math.isnan(v)]
    return float(np.mean(scored)) if scored else None


def carry_masks(results: list[dict], path: str | Path) -> bool:
    """Whether results carry ``segmentation``: all of them or none, else an error naming the first without."""
    with_mask = [isinstance(r.get("segmentation"), list | dict) for r in results]
    if any(with_mask) and not all(with_mask):
        i = with_mask.index(False)
        raise input_error(path, f"[{i}].segmentation", "missing: some results carry masks, so every one must")
    return bool(results) and all(with_mask)


@dataclass
class TaskEvaluation:
    """One task's figure and what the user should know about it."""

    task: int
    name: str
    ap50: float | None
    images: int
    preferred: int
    note: str = ""
    mask_ap50: float | None = None  # only when the predictions carry masks


def evaluate_predictions(
    annotations_dir: str | Path,
    predictions_dir: str | Path,
    split: str = "test",
    tasks: list[int] | None = None,
    catalogue: Catalogue | None = None,
) -> list[TaskEvaluation]:
    """Evaluate ``predictions_dir/task_{t}_{split}.json`` against ``annotations_dir`` for each task."""
    catalogue = catalogue or load_catalogue()
    found = find_task_files(annotations_dir, split)
    wanted = tasks if tasks is not None else [t for t, _ in found]
    if not wanted:
        raise input_error(annotations_dir, None, f"no task_*_{split}.json annotation files")
    missing = [t for t in wanted if (t, split) not in found]
    if missing:
        raise input_error(annotations_dir, None, f"no {split} annotations for tasks {missing}")
    _check_predictions_present(predictions_dir, split, wanted)
    checked = []
    for task in wanted:
        gt = read_task_file(found[(task, split)])
        pred_path = prediction_path(predictions_dir, task, split)
        results, masks = None, False
        if pred_path.exists():
            results = check_results(load_json(pred_path), {img["id"] for img in gt["images"]}, pred_path)
            masks = carry_masks(results, pred_path)
        checked.append((task, gt, results, masks))
    return [_evaluate_one(task, gt, results, catalogue, masks) for task, gt, results, masks in checked]


def _check_predictions_present(predictions_dir: str | Path, split: str, tasks: list[int]) -> None:
    """Refuse a predictions folder that does not exist or holds no results of ``split`` for ``tasks``
    (every task would score 0); a folder missing only some tasks scores those 0 with a note."""
    if not Path(predictions_dir).is_dir():
        raise input_error(predictions_dir, None, "no such predictions folder")
    if not any(prediction_path(predictions_dir, t, split).exists() for t in tasks):
        others = sorted(p.name for p in Path(predictions_dir).glob("task_*_*.json"))
        hint = f" (it holds {others[0]}{' and others' if len(others) > 1 else ''}: another --split?)" if others else ""
        raise input_error(predictions_dir, None, f"no {split} prediction files (task_{{t}}_{split}.json) for tasks "
                                                 f"{tasks}{hint}")


def _evaluate_one(task: int, gt: dict, results: list[dict] | None, catalogue: Catalogue,
                  masks: bool = False) -> TaskEvaluation:
    name = catalogue[task].name if task in catalogue.numbers else f"task {task}"
    preferred = sum(a["category_id"] == PREFERRED for a in gt["annotations"])
    row = TaskEvaluation(task, name, None, len(gt["images"]), preferred)
    if preferred == 0:
        row.note = "no preferred object in the ground truth: no AP, left out of the mean"
        return row
    row.ap50 = evaluate_task(gt, results or [])
    if masks:
        row.mask_ap50 = evaluate_task(gt, results, "segm")
    if results is None:
        row.note = "no prediction file: scored 0"
    elif not results:
        row.note = "no predictions: scored 0"
    return row


def evaluation_frame(rows: list[TaskEvaluation]) -> pd.DataFrame:
    """Rows per task plus a ``mean`` row (the mean of the tasks that have an AP)."""
    frame = pd.DataFrame([{c: getattr(r, c) for c in EVALUATION_COLUMNS} for r in rows], columns=EVALUATION_COLUMNS)
    frame["task"] = frame["task"].astype(object)
    mean = {"task": "mean", "name": "mAP@0.5", "ap50": mean_ap(frame["ap50"]), "mask_ap50": mean_ap(frame["mask_ap50"]),
            "images": int(frame["images"].sum()), "preferred": int(frame["preferred"].sum())}
    return pd.concat([frame, pd.DataFrame([mean])], ignore_index=True)

