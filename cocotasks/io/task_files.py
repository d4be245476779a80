"""Task annotation files ``task_{t}_{split}.json``: COCO instances plus per-object preference labels."""

from __future__ import annotations

import re
from pathlib import Path

from cocotasks.io.atomic import write_json_atomic
from cocotasks.io.jsonio import load_json

PREFERENCE_CATEGORIES = [
    {"id": 0, "name": "not preferred", "supercategory": "preference"},
    {"id": 1, "name": "preferred", "supercategory": "preference"},
]
TASK_FILE_RE = re.compile(r"^task_(\d+)_(train|test)\.json$")


def task_file_path(directory: str | Path, task: int, split: str) -> Path:
    """Path of the annotation file of ``task`` and ``split`` in ``directory``."""
    return Path(directory) / f"task_{task}_{split}.json"


def find_task_files(directory: str | Path, split: str | None = None) -> dict[tuple[int, str], Path]:
    """Map (task, split) to the task files present in ``directory``."""
    found = {}
    for p in sorted(Path(directory).glob("task_*_*.json")):
        m = TASK_FILE_RE.match(p.name)
        if m and (split is None or m.group(2) == split):
            found[(int(m.group(1)), m.group(2))] = p
    return dict(sorted(found.items()))


def read_task_file(path: str | Path, validate: bool = True) -> dict:
    """Read a task file as the plain COCO dict it is, checked by :func:`validate_task_data`."""
    data = load_json(path)
    if validate:
        from cocotasks.validate import validate_task_data

        validate_task_data(data, path)
    return data


def write_task_file(path: str | Path, data: dict) -> None:
    """Write a task file atomically, keeping every field and its order as given."""
    write_json_atomic(path, data)


def build_task_data(
    images: list[dict], annotations: list[dict], labels: dict[int, int], info: dict | None = None
) -> dict:
    """Assemble a task file: every object of ``images`` with ``COCO_category_id`` and a 0/1 label.

    ``annotations`` are COCO objects (with their COCO ``category_id``); ``labels`` maps annotation id to 1
    (preferred) or 0; objects absent from ``labels`` are 0.
    """
    out_anns = []
    for ann in annotations:
        row = {k: v for k, v in ann.items() if k not in ("category_id", "COCO_category_id")}
        row["COCO_category_id"] = ann.get("COCO_category_id", ann["category_id"])
        row["category_id"] = int(labels.get(ann["id"], 0))
        out_anns.append(row)
    return {
        "info": info or {"description": "COCO-Tasks"},
        "images": images,
        "annotations": out_anns,
        "categories": [dict(c) for c in PREFERENCE_CATEGORIES],
    }
