"""Small hand-made COCO-Tasks data for the core tests."""

from __future__ import annotations


def square(x: float, y: float, s: float) -> list[list[float]]:
    """A square polygon with top-left (x, y) and side s."""
    return [[x, y, x + s, y, x + s, y + s, x, y + s]]


def obj(ann_id: int, image_id: int, cls: int, x: float, y: float, s: float, label: int | None = None,
        crowd: int = 0) -> dict:
    """A COCO object; with ``label`` it is a task-file object (COCO_category_id + 0/1 label)."""
    ann = {"id": ann_id, "image_id": image_id, "bbox": [x, y, s, s], "segmentation": square(x, y, s),
           "area": s * s, "iscrowd": crowd}
    if label is None:
        ann["category_id"] = cls
    else:
        ann["COCO_category_id"] = cls
        ann["category_id"] = label
    return ann


def image(image_id: int, w: int = 100, h: int = 80) -> dict:
    return {"id": image_id, "width": w, "height": h, "file_name": f"{image_id:012d}.jpg"}


def task_data(annotations: list[dict], images: list[dict]) -> dict:
    return {"info": {"description": "test"}, "images": images, "annotations": annotations,
            "categories": [{"id": 0, "name": "not preferred"}, {"id": 1, "name": "preferred"}]}
