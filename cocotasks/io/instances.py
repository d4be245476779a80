"""COCO instances files (images, annotations, categories): loading with field checks."""

from __future__ import annotations

from pathlib import Path

from cocotasks.io.errors import input_error
from cocotasks.io.jsonio import load_json, require_keys

IMAGE_FIELDS = ("id", "width", "height", "file_name")
ANNOTATION_FIELDS = ("id", "image_id", "category_id", "bbox", "iscrowd")


def check_instances(data: object, path: str | Path) -> dict:
    """Check the COCO instances structure and the fields every consumer relies on."""
    if not isinstance(data, dict):
        raise input_error(path, None, "expected a COCO instances object at the top level")
    for key in ("images", "annotations"):
        if not isinstance(data.get(key), list):
            raise input_error(path, key, "missing field or not a list")
    if not data["images"]:
        raise input_error(path, "images", "no images")
    image_ids: set[int] = set()
    for i, img in enumerate(data["images"]):
        require_keys(path, f"images[{i}]", img, IMAGE_FIELDS)
        if img["id"] in image_ids:
            raise input_error(path, f"images[{i}].id", f"duplicate image id {img['id']}")
        image_ids.add(img["id"])
    ann_ids: set[int] = set()
    for i, ann in enumerate(data["annotations"]):
        require_keys(path, f"annotations[{i}]", ann, ANNOTATION_FIELDS)
        if ann["id"] in ann_ids:
            raise input_error(path, f"annotations[{i}].id", f"duplicate annotation id {ann['id']}")
        ann_ids.add(ann["id"])
        if ann["image_id"] not in image_ids:
            raise input_error(path, f"annotations[{i}].image_id", f"image {ann['image_id']} is not in images")
        bbox = ann["bbox"]
        if not isinstance(bbox, list) or len(bbox) != 4:
            raise input_error(path, f"annotations[{i}].bbox", "expected [x, y, width, height]")
    return data


def load_instances(path: str | Path) -> dict:
    """Load and check a COCO instances file."""
    return check_instances(load_json(path), path)
