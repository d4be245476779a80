"""The positives-only variant seen in the wild: ``coco_task_{split}{t}.json`` with preferred objects only.

Each file holds all images of one task and split but only its preferred objects, with
``category_id`` = task index 0..13, ``COCO_category_id`` = class, and renumbered annotation ids.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import msgspec
import pandas as pd

from cocotasks.io.atomic import write_text_atomic
from cocotasks.io.errors import input_error
from cocotasks.io.jsonio import parse_json, read_json_bytes
from cocotasks.io.task_files import find_task_files, read_task_file
from cocotasks.io.typed_json import Int64, decode_checked, first_bad, int_column

POSITIVES_FILE_RE = re.compile(r"^coco_task_(train|test)(\d+)\.json$")
POSITIVES_INFO = "COCO-Tasks Dataset"
# the variant's category per task index 0..13: the task's verb phrase, as its files spell it
POSITIVES_CATEGORY_NAMES = (
    "step on ", "sit comfortably on ", "place flowers in ", "get potatoes out of fire with ", "water plant with ",
    "get lemon out of tea with ", "dig hole with ", "open bottle of beer with ", "open parcel with ",
    "serve wine with ", "pour sugar with ", "smear butter with ", "extinguish fire with ", "pound carpet with ",
)
# the fields a converted object copies from the released one
POSITIVES_ANNOTATION_KEYS = ("segmentation", "area", "iscrowd", "image_id", "bbox", "COCO_category_id")
PREFERRED_COLUMNS = ["task", "split", "image_id", "ann_id", "coco_category_id"]


def find_positives_only_files(directory: str | Path, split: str | None = None) -> dict[tuple[int, str], Path]:
    """Map (task, split) to the positives-only files in ``directory``."""
    found = {}
    for p in Path(directory).glob("coco_task_*.json"):
        m = POSITIVES_FILE_RE.match(p.name)
        if m and (split is None or m.group(1) == split):
            found[(int(m.group(2)), m.group(1))] = p
    return dict(sorted(found.items()))


class PositivesImage(msgspec.Struct, gc=False):
    """An image of a positives-only file: its id is all the readers need of it."""

    id: Int64


class PositivesAnnotation(msgspec.Struct, gc=False):
    """A preferred object: its image, class and task index; box and mask are matched as given."""

    image_id: Int64
    bbox: tuple[float, float, float, float]
    segmentation: msgspec.Raw
    COCO_category_id: Int64
    category_id: Int64


class PositivesFile(msgspec.Struct, gc=False):
    """A positives-only file, as its one definition."""

    images: list[PositivesImage]
    annotations: list[PositivesAnnotation]


_DECODER = msgspec.json.Decoder(PositivesFile)


def read_positives_only(path: str | Path, task: int) -> dict:
    """Read one positives-only file, checked as :func:`check_positives_only` checks it, as its plain dict."""
    data = read_json_bytes(path)
    check_positives_only(path, task, data)
    return parse_json(data, path)


def check_positives_only(path: str | Path, task: int, data: bytes | None = None) -> None:
    """Check one positives-only file against :class:`PositivesFile`, its objects carrying the task's index
    (the typed decode only: no dict is built); ``data``: its bytes, when the caller has read them already."""
    data = read_json_bytes(path) if data is None else data
    doc: PositivesFile = decode_checked(_DECODER, data, path)
    index = int_column(doc.annotations, "category_id")
    i = first_bad(index != task - 1)
    if i is not None:
        raise input_error(path, f"annotations[{i}].category_id",
                          f"expected task index {task - 1} for task {task}, got {index[i]}")


def positives_only_path(directory: str | Path, task: int, split: str) -> Path:
    """Path of the positives-only file of ``task`` and ``split`` in ``directory``."""
    return Path(directory) / f"coco_task_{split}{task}.json"


def positives_only_data(data: dict, task: int) -> dict:
    """A released-format task file as the variant holds it: every image, the preferred objects only
    (in the task file's order, renumbered from 0), ``category_id`` = task index."""
    preferred = [a for a in data["annotations"] if a["category_id"] == 1]
    annotations = [{**{k: a[k] for k in POSITIVES_ANNOTATION_KEYS}, "category_id": task - 1, "id": n}
                   for n, a in enumerate(preferred)]
    categories = [{"supercategory": "object", "id": i, "name": name}
                  for i, name in enumerate(POSITIVES_CATEGORY_NAMES)]
    return {"info": POSITIVES_INFO, "images": data["images"], "licenses": "", "annotations": annotations,
            "categories": categories}


def write_positives_only(path: str | Path, data: dict) -> None:
    """Write a positives-only file atomically, formatted as the variant's files are (``json.dumps``)."""
    write_text_atomic(path, json.dumps(data))


def dataset_files(directory: str | Path) -> tuple[str, dict[tuple[int, str], Path]]:
    """The folder's format and its task files, from one scan: ``"released"`` (task_{t}_{split}.json)
    or ``"positives-only"`` (coco_task_{split}{t}.json), and ``{(task, split): path}``."""
    found = find_task_files(directory)
    if found:
        return "released", found
    found = find_positives_only_files(directory)
    if found:
        return "positives-only", found
    raise input_error(directory, None, "no task_{t}_{split}.json nor coco_task_{split}{t}.json files")


def preferred_objects(directory: str | Path, split: str | None = None,
                      files: tuple[str, dict[tuple[int, str], Path]] | None = None) -> tuple[pd.DataFrame, dict]:
    """Preferred objects of a dataset folder in either format, and the image ids per (task, split).

    Returns a frame with columns ``task, split, image_id, ann_id, coco_category_id`` and
    ``{(task, split): [image ids]}``. ``files`` is the folder's :func:`dataset_files` when the caller
    has it already.
    """
    fmt, found = dataset_files(directory) if files is None else files
    found = {key: path for key, path in found.items() if split is None or key[1] == split}
    rows, images = [], {}
    if fmt == "released":
        for (task, sp), path in found.items():
            data = read_task_file(path)
            images[(task, sp)] = [img["id"] for img in data["images"]]
            rows += [(task, sp, a["image_id"], a["id"], a["COCO_category_id"])
                     for a in data["annotations"] if a["category_id"] == 1]
    else:
        for (task, sp), path in found.items():
            data = read_positives_only(path, task)
            images[(task, sp)] = [img["id"] for img in data["images"]]
            rows += [(task, sp, a["image_id"], a.get("id"), a["COCO_category_id"]) for a in data["annotations"]]
    if not images:
        raise input_error(directory, None, f"no task files for split {split}")
    return pd.DataFrame(rows, columns=PREFERRED_COLUMNS), images
