"""Task files read straight into column arrays (ids, classes, labels) for whole-dataset statistics."""

from __future__ import annotations

from dataclasses import dataclass
from itertools import chain
from operator import attrgetter, itemgetter
from pathlib import Path
from typing import Literal

import msgspec
import numpy as np

from cocotasks.io.errors import input_error
from cocotasks.io.jsonio import parse_json, read_json_bytes
from cocotasks.io.typed_json import int_column, typed_scan
from cocotasks.validate import columns_pass, validate_task_data


@dataclass(frozen=True)
class TaskColumns:
    """One task file as arrays in file order: its image ids, and per object its id, image, COCO class
    and 0/1 preference label."""

    image_ids: np.ndarray
    ann_id: np.ndarray
    image_id: np.ndarray
    coco_category_id: np.ndarray
    label: np.ndarray


class _Image(msgspec.Struct, gc=False):
    id: int
    width: float
    height: float


class _Annotation(msgspec.Struct, gc=False):
    """The fields :func:`validate_task_data` requires; those it only requires to be present stay raw."""

    id: int
    image_id: int
    category_id: Literal[0, 1]
    COCO_category_id: int
    bbox: tuple[float, float, float, float]
    segmentation: msgspec.Raw
    area: msgspec.Raw
    iscrowd: msgspec.Raw


class _TaskFile(msgspec.Struct, gc=False):
    images: list[_Image]
    annotations: list[_Annotation]
    categories: list[msgspec.Raw]


_DECODER = msgspec.json.Decoder(_TaskFile)
_ANNOTATION_FIELDS = ("id", "image_id", "COCO_category_id", "category_id")


def read_task_columns(path: str | Path) -> TaskColumns:
    """Read a task file into :class:`TaskColumns`, checked as :func:`~cocotasks.io.task_files.read_task_file`
    checks it.

    msgspec decodes and type-checks the file in one pass without building the polygons, and the
    remaining checks (unique ids, known images, boxes inside their image) run on whole columns. A file
    that fails either goes the per-item way: parsed in full and checked by :func:`validate_task_data`,
    which names the first bad entry, or, when it passes there (an id written ``5.0``, a box of
    ``true``s), converted as it is.
    """
    data = read_json_bytes(path)
    columns = typed_scan(_DECODER, data, _typed_columns)
    if columns is not None:
        return columns
    doc = parse_json(data, path)
    validate_task_data(doc, path)
    return task_columns(doc, path)


def _typed_columns(doc: _TaskFile) -> TaskColumns | None:
    """The columns of a file msgspec has decoded as a task file when every bulk check passes, else None."""
    images, anns = doc.images, doc.annotations
    image_ids = int_column(images, "id")
    sizes = np.fromiter(chain.from_iterable(map(attrgetter("width", "height"), images)), np.float64,
                        2 * len(images)).reshape(-1, 2)
    ann_id, image_id, coco, label = (int_column(anns, field) for field in _ANNOTATION_FIELDS)
    boxes = np.fromiter(chain.from_iterable(map(attrgetter("bbox"), anns)), np.float64, 4 * len(anns))
    if not columns_pass(image_ids, sizes, ann_id, image_id, boxes.reshape(-1, 4)):
        return None
    return TaskColumns(image_ids, ann_id, image_id, coco, label.astype(np.int8))


def task_columns(data: dict, path: str | Path) -> TaskColumns:
    """:class:`TaskColumns` of a task file already parsed and checked by :func:`validate_task_data`;
    an id or class that is not an integer is an error naming the file."""
    images, anns = data["images"], data["annotations"]
    try:
        image_ids = np.fromiter(map(itemgetter("id"), images), np.int64, len(images))
        ann_id, image_id, coco, label = (np.fromiter(map(itemgetter(field), anns), np.int64, len(anns))
                                         for field in _ANNOTATION_FIELDS)
    except (TypeError, ValueError, OverflowError):
        raise input_error(path, "annotations", "ids and COCO_category_id must be integers") from None
    return TaskColumns(image_ids, ann_id, image_id, coco, label.astype(np.int8))
