"""Checks of task files; each failure is one line naming the file and the field."""

from __future__ import annotations

from collections.abc import Collection
from pathlib import Path

import numpy as np

from cocotasks.io.errors import input_error
from cocotasks.io.jsonio import require_keys

TASK_ANNOTATION_FIELDS = (
    "id", "image_id", "bbox", "segmentation", "area", "iscrowd", "COCO_category_id", "category_id",
)
BOX_TOLERANCE = 1.0  # pixels a box may stick out of its image (COCO boxes are rounded polygons)
NUMBERS = {int, float}  # the types an id or an image size may have (JSON numbers, not booleans)


def _number(path: str | Path, where: str, value: object) -> None:
    if type(value) not in NUMBERS:
        raise input_error(path, where, f"must be a number, got {value!r}")


def validate_task_data(data: object, path: str | Path, image_ids: Collection[int] | None = None) -> None:
    """Validate a task file's structure, ids, labels and boxes.

    When ``image_ids`` (the task's image list) is given, every image of the file must be in it.
    """
    if not isinstance(data, dict):
        raise input_error(path, None, "expected a COCO object at the top level")
    for key in ("images", "annotations", "categories"):
        if not isinstance(data.get(key), list):
            raise input_error(path, key, "missing field or not a list")
    sizes: dict[int, tuple[float, float]] = {}
    allowed = set(image_ids) if image_ids is not None else None
    for i, img in enumerate(data["images"]):
        require_keys(path, f"images[{i}]", img, ("id", "width", "height"))
        for key in ("id", "width", "height"):
            _number(path, f"images[{i}].{key}", img[key])
        if img["id"] in sizes:
            raise input_error(path, f"images[{i}].id", f"duplicate image id {img['id']}")
        if allowed is not None and img["id"] not in allowed:
            raise input_error(path, f"images[{i}].id", f"image {img['id']} is absent from the task's image list")
        sizes[img["id"]] = (img["width"], img["height"])
    if not _annotations_pass(data["annotations"], sizes):
        _check_annotations(path, data["annotations"], sizes)


def _annotations_pass(anns: list, sizes: dict[int, tuple[float, float]]) -> bool:
    """Whether every annotation passes, checked in bulk: the fields and their types here, ids, images
    and boxes by :func:`columns_pass`. False sends the caller to the item-by-item loop, which names the
    first failing annotation and field."""
    required = set(TASK_ANNOTATION_FIELDS)
    try:
        if not all(map(required.issubset, anns)):
            return False
        ids = [a["id"] for a in anns]
        labels = [a["category_id"] for a in anns]
        images = [a["image_id"] for a in anns]
        if not set(labels) <= {0, 1} or bool in set(map(type, labels)):
            return False
        if not set(map(type, ids)) | set(map(type, images)) | set(map(type, sizes)) <= {int}:
            return False  # ids written as floats (5.0) are compared exactly one by one
        boxes = np.array([a["bbox"] for a in anns] or np.zeros((0, 4)))
        if boxes.ndim != 2 or boxes.shape[1] != 4 or boxes.dtype.kind not in "biuf" or len(boxes) != len(anns):
            return False
        return columns_pass(np.array(list(sizes)), np.array(list(sizes.values()), dtype=np.float64).reshape(-1, 2),
                            np.array(ids), np.array(images), boxes.astype(np.float64))
    except (TypeError, ValueError, OverflowError):
        return False


def columns_pass(image_ids: np.ndarray, sizes: np.ndarray, ann_ids: np.ndarray, ann_images: np.ndarray,
                 boxes: np.ndarray) -> bool:
    """Whether a task file given as typed columns passes the checks of :func:`validate_task_data`:
    unique image ids (``sizes`` their width and height) and annotation ids, every annotation on one
    of the images, every box inside its image. False sends the caller to the item-by-item checks."""
    order = np.argsort(image_ids, kind="stable")
    known, ids = image_ids[order], np.sort(ann_ids)
    if (known[1:] == known[:-1]).any() or (ids[1:] == ids[:-1]).any():
        return False
    if not len(known):
        return not len(ann_ids)
    at = np.searchsorted(known, ann_images).clip(0, len(known) - 1)
    if not (known[at] == ann_images).all():
        return False
    width, height = sizes[order[at]].T
    return _boxes_inside(boxes, width, height)


def _boxes_inside(boxes: np.ndarray, width: np.ndarray, height: np.ndarray) -> bool:
    """Whether every ``[x, y, w, h]`` row has no negative side and lies inside its image (with
    :data:`BOX_TOLERANCE`)."""
    x, y, w, h = boxes.T
    t = BOX_TOLERANCE
    return not (w < 0).any() | (h < 0).any() | (x < -t).any() | (y < -t).any() | \
        (x + w > width + t).any() | (y + h > height + t).any()


def _check_annotations(path: str | Path, anns: list, sizes: dict[int, tuple[float, float]]) -> None:
    """The checks one annotation at a time: the first failing one is the error."""
    seen: set[int] = set()
    for i, ann in enumerate(anns):
        where = f"annotations[{i}]"
        require_keys(path, where, ann, TASK_ANNOTATION_FIELDS)
        _number(path, f"{where}.id", ann["id"])
        if ann["id"] in seen:
            raise input_error(path, f"{where}.id", f"duplicate annotation id {ann['id']}")
        seen.add(ann["id"])
        if ann["category_id"] not in (0, 1) or isinstance(ann["category_id"], bool):
            raise input_error(path, f"{where}.category_id", f"must be 0 or 1, got {ann['category_id']!r}")
        _number(path, f"{where}.image_id", ann["image_id"])
        if ann["image_id"] not in sizes:
            raise input_error(path, f"{where}.image_id", f"image {ann['image_id']} is not in images")
        _check_box(path, where, ann["bbox"], sizes[ann["image_id"]])


def _check_box(path: str | Path, where: str, bbox: object, size: tuple[float, float]) -> None:
    if not isinstance(bbox, list) or len(bbox) != 4 or not all(isinstance(v, int | float) for v in bbox):
        raise input_error(path, f"{where}.bbox", f"expected [x, y, width, height], got {bbox!r}")
    x, y, w, h = bbox
    width, height = size
    t = BOX_TOLERANCE
    if w < 0 or h < 0 or x < -t or y < -t or x + w > width + t or y + h > height + t:
        raise input_error(path, f"{where}.bbox", f"box {bbox} lies outside the {width}x{height} image")
