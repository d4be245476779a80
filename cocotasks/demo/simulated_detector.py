"""A simulated COCO detector: misses, box jitter, class confusions, duplicates, false positives.

Scores are informative but imperfect: large, unoccluded objects are found more often and scored
higher; confusions, duplicates and false positives score lower on average, with overlap.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence

import numpy as np

from cocotasks.categories import supercategory_of
from cocotasks.demo.classes import demo_classes

MIN_SCORE = 0.03
CONFUSION_RATE = 0.15
DUPLICATE_RATE = 0.1
FALSE_POSITIVES_PER_IMAGE = 2.5


@functools.cache
def _confusable() -> dict[int, tuple[int, ...]]:
    """Demo classes of the same COCO supercategory, per class id."""
    ids = [c.category_id for c in demo_classes().values()]
    return {i: tuple(j for j in ids if j != i and supercategory_of(j) == supercategory_of(i)) for i in ids}


def _sigmoid(x: float) -> float:
    return 1.0 / (1.0 + math.exp(-x))


def _jitter(rng: np.random.Generator, bbox: Sequence[float], spread: float, width: int, height: int) -> list[float]:
    x, y, w, h = bbox
    cx = x + w / 2 + rng.normal(0, spread * w)
    cy = y + h / 2 + rng.normal(0, spread * h)
    w2 = w * math.exp(rng.normal(0, spread * 1.2))
    h2 = h * math.exp(rng.normal(0, spread * 1.2))
    x0, y0 = max(0.0, cx - w2 / 2), max(0.0, cy - h2 / 2)
    x1, y1 = min(float(width), cx + w2 / 2), min(float(height), cy + h2 / 2)
    return [round(x0, 2), round(y0, 2), round(max(1.0, x1 - x0), 2), round(max(1.0, y1 - y0), 2)]


def detect_image(rng: np.random.Generator, image: Mapping, annotations: Sequence[Mapping],
                 visible: Mapping[int, float]) -> list[dict]:
    """Simulated detections of one image from its objects; ``visible`` maps annotation id to the
    visible fraction of the object (occluded objects are harder)."""
    width, height = int(image["width"]), int(image["height"])
    out: list[dict] = []

    def emit(category_id: int, bbox: list[float], score: float) -> None:
        if score >= MIN_SCORE:
            out.append({"image_id": image["id"], "category_id": int(category_id), "bbox": bbox,
                        "score": round(float(score), 4)})

    for ann in annotations:
        if ann["iscrowd"]:
            continue
        vis = visible.get(ann["id"], 1.0)
        ease = math.log(max(ann["area"], 1.0) / 400.0) + 2.0 * (vis - 0.7)
        if rng.random() > 0.92 * _sigmoid(1.0 + 1.2 * ease):
            continue  # missed
        category = ann["category_id"]
        score = _sigmoid(0.8 + 0.9 * ease + rng.normal(0, 1.1))
        options = _confusable().get(category, ())
        if options and rng.random() < CONFUSION_RATE:
            category = options[int(rng.integers(len(options)))]
            score *= 0.6
        emit(category, _jitter(rng, ann["bbox"], 0.08, width, height), score)
        if rng.random() < DUPLICATE_RATE:
            emit(category, _jitter(rng, ann["bbox"], 0.2, width, height), score * 0.5)
    ids = [c.category_id for c in demo_classes().values()]
    for _ in range(int(rng.poisson(FALSE_POSITIVES_PER_IMAGE))):
        w, h = rng.uniform(8, 0.4 * width), rng.uniform(8, 0.4 * height)
        box = [rng.uniform(0, width - w), rng.uniform(0, height - h), w, h]
        emit(ids[int(rng.integers(len(ids)))], [round(float(v), 2) for v in box], _sigmoid(rng.normal(-1.8, 1.2)))
    out.sort(key=lambda d: -d["score"])
    return out
