"""Convert positives-only task files plus COCO instances into the released task-file format."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

from cocotasks.io.errors import input_error
from cocotasks.io.task_files import build_task_data

MATCH_TOLERANCE = 0.01  # pixels: boxes and polygon vertices must agree to this


@dataclass
class ConversionReport:
    """What one conversion did: images kept and skipped, objects in total and marked preferred."""

    task: int
    split: str
    images: int
    skipped_images: int
    objects: int
    preferred: int


def _close(a: list, b: list) -> bool:
    return len(a) == len(b) and all(abs(x - y) <= MATCH_TOLERANCE for x, y in zip(a, b, strict=True))


def _same_mask(a: object, b: object) -> bool:
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(p, q) for p, q in zip(a, b, strict=True))
    return a == b


def match_preferred(preferred: dict, candidates: list[dict]) -> dict | None:
    """The COCO object that a positives-only object stands for: same class, box and mask."""
    for ann in candidates:
        if (ann["category_id"] == preferred["COCO_category_id"] and _close(ann["bbox"], preferred["bbox"])
                and _same_mask(ann.get("segmentation"), preferred["segmentation"])):
            return ann
    return None


def convert_positives_only(positives: dict, instances: dict, task: int, split: str,
                           positives_path: str | Path) -> tuple[dict, ConversionReport]:
    """Released-format data for the images of ``positives`` found in ``instances``.

    Every COCO object of those images is written; those matching a preferred object get label 1.
    A preferred object without a matching COCO object is an error.
    """
    images_by_id = {img["id"]: img for img in instances["images"]}
    anns_by_image: dict[int, list[dict]] = defaultdict(list)
    for ann in instances["annotations"]:
        anns_by_image[ann["image_id"]].append(ann)
    kept = [images_by_id[img["id"]] for img in positives["images"] if img["id"] in images_by_id]
    kept_ids = {img["id"] for img in kept}
    labels: dict[int, int] = {}
    for i, pref in enumerate(positives["annotations"]):
        if pref["image_id"] not in kept_ids:
            continue
        match = match_preferred(pref, anns_by_image[pref["image_id"]])
        if match is None:
            raise input_error(positives_path, f"annotations[{i}]",
                              f"no COCO object of image {pref['image_id']} has this class, bbox and polygon")
        labels[match["id"]] = 1
    annotations = [a for img in kept for a in anns_by_image[img["id"]]]
    data = build_task_data(kept, annotations, labels, {"description": f"COCO-Tasks task {task} {split}"})
    report = ConversionReport(task, split, len(kept), len(positives["images"]) - len(kept), len(annotations),
                              len(labels))
    return data, report
