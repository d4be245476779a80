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


# Changes that make a task file bad (annotations 0 and 1 on image 1 of 100 x 80), and the error's field.
BAD_TASK_FILES = [
    (lambda d: d["annotations"][0].pop("bbox"), r"annotations\[0\]\.bbox: missing field"),
    (lambda d: d["annotations"][0].pop("segmentation"), r"annotations\[0\]\.segmentation: missing field"),
    (lambda d: d["annotations"][1].pop("area"), r"annotations\[1\]\.area: missing field"),
    (lambda d: d["annotations"][1].update(id=7), r"annotations\[1\]\.id: duplicate annotation id 7"),
    (lambda d: d["annotations"][0].update(category_id=2), r"annotations\[0\]\.category_id: Invalid enum value 2"),
    (lambda d: d["annotations"][1].update(category_id=True),
     r"annotations\[1\]\.category_id: Expected `int`, got `bool`"),
    (lambda d: d["annotations"][0].update(bbox=[90, 5, 20, 20]), r"annotations\[0\]\.bbox: box .* outside"),
    (lambda d: d["annotations"][1].update(bbox=[5, 5, -1, 2]), r"annotations\[1\]\.bbox: box .* outside"),
    (lambda d: d["annotations"][0].update(bbox=[1, 2, 3]), r"annotations\[0\]\.bbox: Expected `array` of length 4"),
    (lambda d: d["annotations"][0].update(image_id=3), r"annotations\[0\]\.image_id: image 3 is not in images"),
    (lambda d: d["images"].append(image(1)), r"images\[1\]\.id: duplicate image id 1"),
    (lambda d: d["images"][0].pop("height"), r"images\[0\]\.height: missing field"),
    (lambda d: d.pop("categories"), "categories: missing field"),
    (lambda d: d.update(annotations={}), "annotations: Expected `array`, got `object`"),
]
