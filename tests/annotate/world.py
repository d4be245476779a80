"""A tiny generated campaign world: JPEG images, COCO instances with polygon and RLE masks, image lists."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
from pycocotools import mask as mask_utils

WIDTH, HEIGHT = 160, 120
CLASSES = (62, 44, 46, 47, 49, 86)  # chair, bottle, wine glass, cup, knife, vase


def _rectangle(x: float, y: float, w: float, h: float) -> list[float]:
    return [x, y, x + w, y, x + w, y + h, x, y + h]


def make_world(root: Path, images: int = 6, tasks: tuple[int, ...] = (1, 10), test_every: int = 3) -> dict:
    """Write ``root/instances.json``, ``root/images/*.jpg`` and ``root/lists/imgIds_task_{t}_{split}.txt``.

    Image ``n`` holds three polygon objects (the middle one in two segments), one non-crowd RLE object
    (compressed counts) and one crowd region (uncompressed RLE). Every ``test_every``-th image is a
    test image. Returns the instances dict.
    """
    (root / "images").mkdir(parents=True, exist_ok=True)
    (root / "lists").mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(7)
    coco_images, annotations = [], []
    ann_id = 1000
    for n in range(1, images + 1):
        image_id = 100 + n
        name = f"{image_id:012d}.jpg"
        pixels = rng.integers(60, 200, size=(HEIGHT, WIDTH, 3), dtype=np.uint8)
        cv2.imwrite(str(root / "images" / name), pixels)
        coco_images.append({"id": image_id, "file_name": name, "width": WIDTH, "height": HEIGHT})
        shapes = [
            [_rectangle(10, 10, 30, 30)],
            [_rectangle(60, 10, 20, 20), _rectangle(60, 40, 20, 20)],
            [_rectangle(100, 10, 40, 30)],
        ]
        for k, polygons in enumerate(shapes):
            xs, ys = polygons[0][0::2], polygons[-1][1::2]
            box = [min(xs), polygons[0][1], max(xs) - min(xs), max(ys) - polygons[0][1]]
            annotations.append(
                {
                    "id": ann_id,
                    "image_id": image_id,
                    "category_id": CLASSES[(n + k) % len(CLASSES)],
                    "segmentation": polygons,
                    "area": box[2] * box[3],
                    "bbox": box,
                    "iscrowd": 0,
                }
            )
            ann_id += 1
        blob = np.zeros((HEIGHT, WIDTH), dtype=np.uint8)
        cv2.circle(blob, (40, 85), 18, 1, -1)
        rle = mask_utils.encode(np.asfortranarray(blob))
        annotations.append(
            {
                "id": ann_id,
                "image_id": image_id,
                "category_id": 44,
                "area": float(blob.sum()),
                "segmentation": {"size": [HEIGHT, WIDTH], "counts": rle["counts"].decode()},
                "bbox": [22.0, 67.0, 37.0, 37.0],
                "iscrowd": 0,
            }
        )
        ann_id += 1
        crowd = np.zeros((HEIGHT, WIDTH), dtype=np.uint8)
        crowd[80:115, 90:150] = 1
        annotations.append(
            {
                "id": ann_id,
                "image_id": image_id,
                "category_id": 1,
                "area": float(crowd.sum()),
                "segmentation": {"size": [HEIGHT, WIDTH], "counts": _uncompressed_counts(crowd)},
                "bbox": [90.0, 80.0, 60.0, 35.0],
                "iscrowd": 1,
            }
        )
        ann_id += 1
    instances = {
        "images": coco_images,
        "annotations": annotations,
        "categories": [{"id": c, "name": str(c), "supercategory": "x"} for c in (1, *CLASSES)],
    }
    (root / "instances.json").write_text(json.dumps(instances))
    ids = [img["id"] for img in coco_images]
    for task in tasks:
        for split, chosen in (
            ("train", [i for j, i in enumerate(ids) if (j + 1) % test_every]),
            ("test", [i for j, i in enumerate(ids) if (j + 1) % test_every == 0]),
        ):
            (root / "lists" / f"imgIds_task_{task}_{split}.txt").write_text("".join(f"{i}\n" for i in chosen))
    return instances


def _uncompressed_counts(mask: np.ndarray) -> list[int]:
    """COCO's uncompressed RLE: run lengths in column-major order, starting with zeros."""
    flat = mask.flatten(order="F")
    counts, current, run = [], 0, 0
    for value in flat:
        if value == current:
            run += 1
        else:
            counts.append(run)
            current, run = value, 1
    counts.append(run)
    return [int(c) for c in counts]
