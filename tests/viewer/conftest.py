"""A three-image dataset for the viewer: tasks 1 and 2, JPEGs, votes and predictions."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import orjson
import pytest

from cocotasks.io.task_files import build_task_data, task_file_path, write_task_file
from cocotasks.io.votes import write_votes

CHAIR, COUCH, BOTTLE = 62, 63, 44


def box(ann_id: int, image_id: int, cls: int, x: float, y: float, s: float) -> dict:
    return {"id": ann_id, "image_id": image_id, "category_id": cls, "iscrowd": 0, "area": s * s,
            "bbox": [x, y, s, s], "segmentation": [[x, y, x + s, y, x + s, y + s, x, y + s]]}


# image 10: two chairs (task 1 picks 1), image 11: a couch and a bottle, image 12: a chair alone
OBJECTS = {10: [box(1, 10, CHAIR, 10, 10, 40), box(2, 10, CHAIR, 80, 10, 40)],
           11: [box(3, 11, COUCH, 10, 10, 60), box(4, 11, BOTTLE, 100, 20, 20)],
           12: [box(5, 12, CHAIR, 30, 30, 50)]}
TASKS = {1: ([10, 11, 12], {1: 1, 3: 1, 5: 1}), 2: ([11, 12], {3: 1, 5: 1})}


@pytest.fixture
def dataset(tmp_path: Path) -> dict[str, Path]:
    annotations, images = tmp_path / "annotations", tmp_path / "images"
    images.mkdir()
    for image_id in OBJECTS:
        cv2.imwrite(str(images / f"{image_id:012d}.jpg"), np.full((120, 160, 3), 60 + image_id, np.uint8))
    for task, (ids, labels) in TASKS.items():
        records = [{"id": i, "width": 160, "height": 120, "file_name": f"{i:012d}.jpg"} for i in ids]
        write_task_file(task_file_path(annotations, task, "test"),
                        build_task_data(records, [o for i in ids for o in OBJECTS[i]], labels))
    # task 1: annotators split on image 10 (object 2: 2 of 5), unanimous elsewhere
    votes = {1: {10: {a: {1: 1, 2: int(a in "ab")} for a in "abcde"},
                 11: {a: {3: 1, 4: 0} for a in "abcde"}, 12: {a: {5: 1} for a in "abcde"}}}
    write_votes(tmp_path / "votes_test.json", votes)
    predictions = tmp_path / "predictions"
    predictions.mkdir()
    # task 1: right on 10 and 12, a false positive on 11 (the bottle) and the couch missed
    results = [(10, [10, 10, 40, 40], 0.9), (10, [80, 10, 40, 40], 0.2), (11, [100, 20, 20, 20], 0.8),
               (11, [10, 10, 60, 60], 0.3), (12, [30, 30, 50, 50], 0.7)]
    (predictions / "task_1_test.json").write_bytes(orjson.dumps(
        [{"image_id": i, "category_id": 1, "bbox": b, "score": s} for i, b, s in results]))
    (predictions / "task_2_test.json").write_bytes(orjson.dumps(
        [{"image_id": 11, "category_id": 1, "bbox": [10, 10, 60, 60], "score": 0.9}]))
    return {"annotations": annotations, "images": images, "votes": tmp_path / "votes_test.json",
            "predictions": predictions, "root": tmp_path}
