"""A hand-made world small enough to compute Table 1 and agreement by hand (see test_table1.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from cocotasks.io.task_files import build_task_data, task_file_path, write_task_file
from cocotasks.io.votes import write_votes

CHAIR, COUCH, BED, TABLE, BENCH = 62, 63, 65, 67, 15
# object id -> (image id, COCO class)
OBJECTS = {1: (100, CHAIR), 2: (100, CHAIR), 3: (100, COUCH), 4: (101, CHAIR), 5: (101, TABLE),
           6: (200, CHAIR), 7: (200, BENCH), 8: (102, COUCH), 9: (201, BED)}
# (task, split) -> {image id: {object id: label}}
LABELS = {
    (1, "train"): {100: {1: 1, 2: 0, 3: 0}, 101: {4: 1, 5: 1}},
    (1, "test"): {200: {6: 0, 7: 0}},
    (2, "train"): {100: {1: 1, 2: 1, 3: 1}, 102: {8: 0}},
    (2, "test"): {201: {9: 1}},
}
# task 1 only: object 1 3/3 yes, 2 1/3, 3 0/3, 4 and 5 2/2 yes
VOTES = {1: {
    100: {"a": {1: 1, 2: 0, 3: 0}, "b": {1: 1, 2: 1, 3: 0}, "c": {1: 1, 2: 0, 3: 0}},
    101: {"a": {4: 1, 5: 1}, "b": {4: 1, 5: 1}},
}}


def coco_object(ann_id: int) -> dict:
    """A COCO object with a square box and polygon."""
    image_id, category = OBJECTS[ann_id]
    x = 10.0 * ann_id
    return {"id": ann_id, "image_id": image_id, "category_id": category, "iscrowd": 0, "area": 25.0,
            "bbox": [x, 5.0, 5.0, 5.0], "segmentation": [[x, 5.0, x + 5, 5.0, x + 5, 10.0, x, 10.0]]}


def write_world(directory: Path, labels: dict = LABELS) -> Path:
    """Write ``labels`` as released-format task files into ``directory/annotations``."""
    annotations = directory / "annotations"
    for (task, split), images in labels.items():
        image_dicts = [{"id": i, "width": 640, "height": 480, "file_name": f"{i}.jpg"} for i in images]
        anns = [coco_object(a) for objs in images.values() for a in objs]
        flat = {a: v for objs in images.values() for a, v in objs.items()}
        write_task_file(task_file_path(annotations, task, split), build_task_data(image_dicts, anns, flat))
    return annotations


@pytest.fixture
def world(tmp_path: Path) -> tuple[Path, Path]:
    """``(annotations folder, votes file)`` of the hand-made world."""
    annotations = write_world(tmp_path)
    votes = tmp_path / "votes.json"
    write_votes(votes, VOTES)
    return annotations, votes
