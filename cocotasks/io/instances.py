"""COCO instances files (images, annotations, categories): one typed definition, checked on whole columns."""

from __future__ import annotations

import functools
import mmap
from dataclasses import dataclass
from pathlib import Path

import msgspec
import numpy as np

from cocotasks.io.errors import input_error
from cocotasks.io.jsonio import parse_json, read_json_bytes
from cocotasks.io.typed_json import Int64, decode_checked, first_bad, first_repeat, int_column, positions

# the format's one definition: the fields of an image and of an object that consumers rely on (others are
# kept, unread; the mask is left to its readers)
IMAGE_FIELDS = {"id": Int64, "width": float, "height": float, "file_name": str}
ANNOTATION_FIELDS = {"id": Int64, "image_id": Int64, "category_id": Int64,
                     "bbox": tuple[float, float, float, float], "iscrowd": Int64}
POOL_FIELDS = (("id",), ("image_id", "category_id", "iscrowd"))  # what the sampling pool reads


@functools.cache
def _decoder(pool_only: bool) -> msgspec.json.Decoder:
    """The definition's decoder: every field, or only :data:`POOL_FIELDS` (the rest skipped unbuilt)."""
    image_fields, annotation_fields = POOL_FIELDS if pool_only else (IMAGE_FIELDS, ANNOTATION_FIELDS)
    image = msgspec.defstruct("InstancesImage", [(f, IMAGE_FIELDS[f]) for f in image_fields], gc=False)
    annotation = msgspec.defstruct("InstancesAnnotation", [(f, ANNOTATION_FIELDS[f]) for f in annotation_fields],
                                   gc=False)
    document = msgspec.defstruct("Instances", [("images", list[image]), ("annotations", list[annotation]),
                                              ("categories", list[dict], msgspec.field(default_factory=list))],
                                 gc=False)
    return msgspec.json.Decoder(document)


@dataclass(frozen=True)
class InstanceColumns:
    """An instances file as arrays in file order, and its categories."""

    image_ids: np.ndarray
    ann_id: np.ndarray | None  # None where only the pool's fields were read
    ann_image: np.ndarray
    ann_category: np.ndarray
    ann_crowd: np.ndarray
    categories: list[dict]


def decode_instances(data: bytes | mmap.mmap, path: str | Path, pool_only: bool = False) -> InstanceColumns:
    """The checked columns of the instances file whose bytes (or mapped pages) are ``data``.

    Every field of the definition is decoded and checked; with ``pool_only``, only :data:`POOL_FIELDS`
    (image ids; each object's image, class and crowd flag), which is all the sampling pool reads.
    """
    doc = decode_checked(_decoder(pool_only), data, path)
    images, anns = doc.images, doc.annotations
    columns = InstanceColumns(int_column(images, "id"), None if pool_only else int_column(anns, "id"),
                              *(int_column(anns, f) for f in POOL_FIELDS[1]), doc.categories)
    check_instance_columns(columns, path)
    return columns


def check_instance_columns(columns: InstanceColumns, path: str | Path) -> None:
    """The rules across rows: some images, unique image and annotation ids, every annotation on one of
    the images, ``iscrowd`` 0 or 1 (annotation ids where read). The first failing row is the error."""
    if not columns.image_ids.size:
        raise input_error(path, "images", "no images")
    for section, ids, what in (("images", columns.image_ids, "image"), ("annotations", columns.ann_id, "annotation")):
        i = None if ids is None else first_repeat(ids)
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
