"""COCO instances files (images, annotations, categories): one typed definition, checked on whole columns."""

from __future__ import annotations

import mmap
from dataclasses import dataclass
from pathlib import Path

import msgspec
import numpy as np

from cocotasks.io.errors import input_error
from cocotasks.io.jsonio import parse_json, read_json_bytes
from cocotasks.io.typed_json import Int64, decode_checked, first_bad, first_repeat, int_column, positions


class InstancesImage(msgspec.Struct, gc=False):
    """An image: the fields every consumer relies on (others are kept, unread)."""

    id: Int64
    width: float
    height: float
    file_name: str


class InstancesAnnotation(msgspec.Struct, gc=False):
    """An object: ids, COCO class, crowd flag and box (the mask is left to its readers)."""

    id: Int64
    image_id: Int64
    category_id: Int64
    bbox: tuple[float, float, float, float]
    iscrowd: Int64


class Instances(msgspec.Struct, gc=False):
    """A COCO instances file, as its one definition; ``categories`` are kept as the dicts they are."""

    images: list[InstancesImage]
    annotations: list[InstancesAnnotation]
    categories: list[dict] = msgspec.field(default_factory=list)


_DECODER = msgspec.json.Decoder(Instances)


@dataclass(frozen=True)
class InstanceColumns:
    """An instances file as arrays in file order, and its categories."""

    image_ids: np.ndarray
    ann_id: np.ndarray
    ann_image: np.ndarray
    ann_category: np.ndarray
    ann_crowd: np.ndarray
    categories: list[dict]


def decode_instances(data: bytes | mmap.mmap, path: str | Path) -> InstanceColumns:
    """The checked columns of the instances file whose bytes (or mapped pages) are ``data``."""
    doc: Instances = decode_checked(_DECODER, data, path)
    images, anns = doc.images, doc.annotations
    columns = InstanceColumns(int_column(images, "id"), *(int_column(anns, f) for f in (
        "id", "image_id", "category_id", "iscrowd")), doc.categories)
    check_instance_columns(columns, path)
    return columns


def check_instance_columns(columns: InstanceColumns, path: str | Path) -> None:
    """The rules across rows: some images, unique image and annotation ids, every annotation on one of
    the images, ``iscrowd`` 0 or 1. The first failing row is the error."""
    if not columns.image_ids.size:
        raise input_error(path, "images", "no images")
    for section, ids, what in (("images", columns.image_ids, "image"), ("annotations", columns.ann_id, "annotation")):
        i = first_repeat(ids)
        if i is not None:
            raise input_error(path, f"{section}[{i}].id", f"duplicate {what} id {ids[i]}")
    crowd = columns.ann_crowd
    i = first_bad((crowd != 0) & (crowd != 1))
    if i is not None:
        raise input_error(path, f"annotations[{i}].iscrowd", f"expected 0 or 1, got {crowd[i]}")
    i = first_bad(~positions(columns.image_ids, columns.ann_image)[1])
    if i is not None:
        raise input_error(path, f"annotations[{i}].image_id", f"image {columns.ann_image[i]} is not in images")


def load_instances(path: str | Path) -> dict:
    """Load a COCO instances file as the plain dict it is, checked by :func:`decode_instances`."""
    data = read_json_bytes(path)
    decode_instances(data, path)
    return parse_json(data, path)
