"""Checks of task files; each failure is one line naming the file and the field."""

from __future__ import annotations

from collections.abc import Collection
from pathlib import Path

from cocotasks.errors import input_error

TASK_ANNOTATION_FIELDS = (
    "id", "image_id", "bbox", "segmentation", "area", "iscrowd", "COCO_category_id", "category_id",
)
BOX_TOLERANCE = 1.0  # pixels a box may stick out of its image (COCO boxes are rounded polygons)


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
        for key in ("id", "width", "height"):
            if not isinstance(img, dict) or key not in img:
                raise input_error(path, f"images[{i}].{key}", "missing field")
        if img["id"] in sizes:
            raise input_error(path, f"images[{i}].id", f"duplicate image id {img['id']}")
        if allowed is not None and img["id"] not in allowed:
            raise input_error(path, f"images[{i}].id", f"image {img['id']} is absent from the task's image list")
        sizes[img["id"]] = (img["width"], img["height"])
    seen: set[int] = set()
    for i, ann in enumerate(data["annotations"]):
        where = f"annotations[{i}]"
        if not isinstance(ann, dict):
            raise input_error(path, where, "expected an object")
        for key in TASK_ANNOTATION_FIELDS:
            if key not in ann:
                raise input_error(path, f"{where}.{key}", "missing field")
        if ann["id"] in seen:
            raise input_error(path, f"{where}.id", f"duplicate annotation id {ann['id']}")
        seen.add(ann["id"])
        if ann["category_id"] not in (0, 1) or isinstance(ann["category_id"], bool):
            raise input_error(path, f"{where}.category_id", f"must be 0 or 1, got {ann['category_id']!r}")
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
