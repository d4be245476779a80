"""Task annotation files ``task_{t}_{split}.json``: COCO instances plus per-object preference labels.

:class:`TaskFile` is the format's one definition (the fields and their types); :func:`check_task_columns`
holds the rules across rows. Every reader goes through both, so each failure is one line naming the
file, the row and the field.
"""

from __future__ import annotations

import re
from collections.abc import Collection
from dataclasses import dataclass
from itertools import chain
from operator import attrgetter
from pathlib import Path
from typing import Literal

import msgspec
import numpy as np

from cocotasks.io.atomic import write_json_atomic
from cocotasks.io.errors import input_error
from cocotasks.io.jsonio import parse_json, read_json_bytes
from cocotasks.io.typed_json import Int64, decode_checked, first_bad, first_repeat, int_column, positions

PREFERENCE_CATEGORIES = [
    {"id": 0, "name": "not preferred", "supercategory": "preference"},
    {"id": 1, "name": "preferred", "supercategory": "preference"},
]
TASK_FILE_RE = re.compile(r"^task_(\d+)_(train|test)\.json$")
BOX_TOLERANCE = 1.0  # pixels a box may stick out of its image (COCO boxes are rounded polygons)


class TaskImage(msgspec.Struct, gc=False):
    """An image of a task file: the fields every reader relies on (others are kept, unread)."""

    id: Int64
    width: float
    height: float


class TaskAnnotation(msgspec.Struct, gc=False):
    """An object of a task file; the fields that need only be present stay raw (unbuilt)."""

    id: Int64
    image_id: Int64
    category_id: Literal[0, 1]
    COCO_category_id: Int64
    bbox: tuple[float, float, float, float]
    segmentation: msgspec.Raw
    area: msgspec.Raw
    iscrowd: msgspec.Raw


class TaskFile(msgspec.Struct, gc=False):
    """A task file, as its one definition: COCO's three lists with the fields above."""

    images: list[TaskImage]
    annotations: list[TaskAnnotation]
    categories: list[msgspec.Raw]


_DECODER = msgspec.json.Decoder(TaskFile)


@dataclass(frozen=True)
class TaskColumns:
    """One task file as arrays in file order: its image ids, and per object its id, image, COCO class
    and 0/1 preference label."""

    image_ids: np.ndarray
    ann_id: np.ndarray
    image_id: np.ndarray
    coco_category_id: np.ndarray
    label: np.ndarray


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


def read_task_columns(path: str | Path, image_list: Collection[int] | None = None,
                      data: bytes | None = None) -> TaskColumns:
    """Read and check a task file into :class:`TaskColumns` (polygons are skipped unbuilt).

    With ``image_list`` (the task's image list), every image of the file must be in it; ``data``: the file's
    bytes, when the caller has read them already.
    """
    data = read_json_bytes(path) if data is None else data
    return task_columns(decode_checked(_DECODER, data, path), path, image_list)


def read_task_file(path: str | Path, validate: bool = True) -> dict:
    """Read a task file as the plain COCO dict it is, checked as :func:`read_task_columns` checks it."""
    data = read_json_bytes(path)
    if validate:
        read_task_columns(path, data=data)
    return parse_json(data, path)


def task_columns(doc: TaskFile, path: str | Path, image_list: Collection[int] | None = None) -> TaskColumns:
    """The columns of a decoded task file, checked by :func:`check_task_columns`."""
    images, anns = doc.images, doc.annotations
    image_ids = int_column(images, "id")
    sizes = np.fromiter(chain.from_iterable(map(attrgetter("width", "height"), images)), np.float64,
                        2 * len(images)).reshape(-1, 2)
    ann_id, image_id, coco, label = (int_column(anns, f) for f in ("id", "image_id", "COCO_category_id",
                                                                     "category_id"))
    boxes = np.fromiter(chain.from_iterable(map(attrgetter("bbox"), anns)), np.float64, 4 * len(anns))
    check_task_columns(path, image_ids, sizes, ann_id, image_id, boxes.reshape(-1, 4), image_list)
    return TaskColumns(image_ids, ann_id, image_id, coco, label.astype(np.int8))


def check_task_columns(path: str | Path, image_ids: np.ndarray, sizes: np.ndarray, ann_id: np.ndarray,
                       ann_image: np.ndarray, boxes: np.ndarray, image_list: Collection[int] | None = None) -> None:
    """The rules across rows of a task file, on whole columns; the first failing row is the error.

    Image ids are unique (``sizes`` their width and height) and, with ``image_list``, listed;
    annotation ids are unique; every annotation is on one of the images, with a box ``[x, y, w, h]``
    of no negative side inside its image (give or take :data:`BOX_TOLERANCE`).
    """
    i = first_repeat(image_ids)
    if i is not None:
        raise input_error(path, f"images[{i}].id", f"duplicate image id {image_ids[i]}")
    if image_list is not None:
        _, listed = positions(np.fromiter(image_list, np.int64), image_ids)
        i = first_bad(~listed)
        if i is not None:
            raise input_error(path, f"images[{i}].id", f"image {image_ids[i]} is absent from the task's image list")
    i = first_repeat(ann_id)
    if i is not None:
        raise input_error(path, f"annotations[{i}].id", f"duplicate annotation id {ann_id[i]}")
    at, known = positions(image_ids, ann_image)
    i = first_bad(~known)
    if i is not None:
        raise input_error(path, f"annotations[{i}].image_id", f"image {ann_image[i]} is not in images")
    (width, height), (x, y, w, h), t = sizes[at].T, boxes.T, BOX_TOLERANCE
    i = first_bad((w < 0) | (h < 0) | (x < -t) | (y < -t) | (x + w > width + t) | (y + h > height + t))
    if i is not None:
        box = ", ".join(f"{v:g}" for v in boxes[i])
        raise input_error(path, f"annotations[{i}].bbox",
                          f"box [{box}] lies outside the {width[i]:g}x{height[i]:g} image")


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
