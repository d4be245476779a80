"""The sampling pool: image ids and non-crowd (image, class) counts read fast from a COCO instances file."""

from __future__ import annotations

import contextlib
import hashlib
import mmap
import os
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import msgspec
import numpy as np
from tqdm import tqdm

from cocotasks.categories import category_by_id
from cocotasks.io.errors import input_error
from cocotasks.io.jsonio import load_json
from cocotasks.io.typed_json import int_column, typed_scan


class _Image(msgspec.Struct, gc=False):
    """The one field of an image that sampling reads."""

    id: int


class _Object(msgspec.Struct, gc=False):
    """The fields of an annotation that sampling reads; masks, boxes and the rest are skipped unbuilt."""

    image_id: int
    category_id: int
    iscrowd: int


class _Instances(msgspec.Struct, gc=False):
    """What sampling reads of an instances file: checked against these types while it is scanned."""

    images: list[_Image]
    annotations: list[_Object]
    categories: object = msgspec.field(default_factory=list)


_DECODER = msgspec.json.Decoder(_Instances)


@dataclass(frozen=True)
class ImagePool:
    """Images of one instances file and their non-crowd objects, counted per (image, COCO class).

    ``image_ids`` is sorted ascending; ``pair_image`` indexes into it, and ``pair_category`` /
    ``pair_count`` give each (image, class) pair with at least one non-crowd object.
    """

    source: str
    sha256: str
    image_ids: np.ndarray
    pair_image: np.ndarray
    pair_category: np.ndarray
    pair_count: np.ndarray
    crowd_objects: int

    @property
    def size(self) -> int:
        """Number of images in the pool."""
        return int(self.image_ids.size)

    @property
    def objects(self) -> int:
        """Number of non-crowd objects."""
        return int(self.pair_count.sum())

    def index_of(self, image_ids: np.ndarray) -> np.ndarray:
        """Positions of ``image_ids`` in the pool, -1 for ids the pool does not hold."""
        ids = np.asarray(image_ids, dtype=np.int64)
        if self.size == 0:
            return np.full(ids.shape, -1, dtype=np.int64)
        pos = np.searchsorted(self.image_ids, ids)
        pos = np.minimum(pos, self.size - 1)
        return np.where(self.image_ids[pos] == ids, pos, -1)

    def without(self, image_ids: np.ndarray) -> ImagePool:
        """The pool minus the given image ids (ids it does not hold are ignored)."""
        keep = ~np.isin(self.image_ids, np.asarray(image_ids, dtype=np.int64))
        new_index = np.cumsum(keep) - 1
        pair_keep = keep[self.pair_image]
        return ImagePool(
            source=self.source,
            sha256=self.sha256,
            image_ids=self.image_ids[keep],
            pair_image=new_index[self.pair_image[pair_keep]],
            pair_category=self.pair_category[pair_keep],
            pair_count=self.pair_count[pair_keep],
            crowd_objects=self.crowd_objects,
        )


def merge_pools(pools: list[ImagePool]) -> ImagePool:
    """One pool holding the images of several (e.g. train2014 and val2014); shared ids are an error."""
    if len(pools) == 1:
        return pools[0]
    ids = np.concatenate([p.image_ids for p in pools])
    order = np.argsort(ids, kind="stable")
    dup = np.flatnonzero(ids[order][1:] == ids[order][:-1])
    if dup.size:
        sources = ", ".join(p.source for p in pools)
        raise input_error(sources, "images", f"image id {int(ids[order][dup[0]])} is in more than one file")
    offsets = np.cumsum([0] + [p.size for p in pools[:-1]])
    new_index = np.empty_like(order)
    new_index[order] = np.arange(order.size)
    pair_image = np.concatenate([new_index[p.pair_image + off] for p, off in zip(pools, offsets, strict=True)])
    return ImagePool(
        source=" + ".join(p.source for p in pools),
        sha256=hashlib.sha256("".join(p.sha256 for p in pools).encode()).hexdigest(),
        image_ids=ids[order],
        pair_image=pair_image,
        pair_category=np.concatenate([p.pair_category for p in pools]),
        pair_count=np.concatenate([p.pair_count for p in pools]),
        crowd_objects=sum(p.crowd_objects for p in pools),
    )


def read_pool(path: str | Path, progress: bool = False) -> ImagePool:
    """Read the images and object classes of a COCO instances file (masks are skipped unbuilt).

    One typed scan of the file builds only the fields sampling needs. A file that does not fit
    those types is read again in full, so that the error names the file and the exact field.
    """
    path = Path(path)
    with tqdm(total=3, desc=f"reading {path.name}", unit="step", disable=None if progress else True) as bar, \
            ThreadPoolExecutor(max_workers=1) as hasher:
        with _mapped(path) as raw:  # the page cache itself: no copy of the file
            digest = hasher.submit(_sha256, raw)  # hashlib lets go of the GIL: hashing overlaps the scan
            bar.update()
            columns = typed_scan(_DECODER, raw, _scan)  # None: the file does not fit, or an id is beyond int64
            sha256 = digest.result()
        bar.update()
        if columns is None:
            pool = pool_from_instances(load_json(path), path, sha256)
        else:
            pool = _pool_from_columns(path, sha256, *columns)
        bar.update()
    return pool


def _scan(doc: _Instances) -> tuple[object, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Categories and the id columns of :func:`_pool_from_columns` from the typed scan."""
    return (
        doc.categories,
        int_column(doc.images, "id"),
        int_column(doc.annotations, "image_id"),
        int_column(doc.annotations, "category_id"),
        int_column(doc.annotations, "iscrowd"),
    )


def pool_from_instances(data: object, path: str | Path, sha256: str = "") -> ImagePool:
    """Build a pool from a parsed instances document, checking the fields sampling relies on."""
    if not isinstance(data, dict):
        raise input_error(path, None, "expected a COCO instances object at the top level")
    for key in ("images", "annotations"):
        if not isinstance(data.get(key), list):
            raise input_error(path, key, "missing field or not a list")
    images, annotations = data["images"], data["annotations"]
    return _pool_from_columns(
        path,
        sha256,
        data.get("categories", []),
        _int_column(images, "id", path, "images"),
        _int_column(annotations, "image_id", path, "annotations"),
        _int_column(annotations, "category_id", path, "annotations"),
        _int_column(annotations, "iscrowd", path, "annotations"),
    )


def _pool_from_columns(
    path: str | Path,
    sha256: str,
    categories: object,
    image_ids: np.ndarray,
    ann_image: np.ndarray,
    ann_category: np.ndarray,
    ann_crowd: np.ndarray,
) -> ImagePool:
    """Build a pool from the id columns, checking what sampling relies on (rows named by index)."""
    if not image_ids.size:
        raise input_error(path, "images", "no images")
    _check_categories(categories, path)
    order = np.argsort(image_ids, kind="stable")
    sorted_ids = image_ids[order]
    dup = np.flatnonzero(sorted_ids[1:] == sorted_ids[:-1])
    if dup.size:
        where = int(order[dup[0] + 1])
        raise input_error(path, f"images[{where}].id", f"duplicate image id {int(sorted_ids[dup[0]])}")

    bad_crowd = np.flatnonzero((ann_crowd != 0) & (ann_crowd != 1))
    if bad_crowd.size:
        i = int(bad_crowd[0])
        raise input_error(path, f"annotations[{i}].iscrowd", f"expected 0 or 1, got {int(ann_crowd[i])}")
    pos = np.minimum(np.searchsorted(sorted_ids, ann_image), sorted_ids.size - 1)
    missing = np.flatnonzero(sorted_ids[pos] != ann_image)
    if missing.size:
        i = int(missing[0])
        raise input_error(path, f"annotations[{i}].image_id", f"image {int(ann_image[i])} is not in images")

    solid = ann_crowd == 0
    pair_image, pair_category, pair_count = _count_pairs(pos[solid], ann_category[solid])
    return ImagePool(
        source=str(path),
        sha256=sha256,
        image_ids=sorted_ids,
        pair_image=pair_image,
        pair_category=pair_category,
        pair_count=pair_count,
        crowd_objects=int((~solid).sum()),
    )


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@contextlib.contextmanager
def _mapped(path: Path) -> Iterator[mmap.mmap]:
    """The file mapped read-only; a missing or empty file is a one-line error."""
    try:
        with open(path, "rb") as f:
            if os.fstat(f.fileno()).st_size == 0:
                raise input_error(path, None, "file is empty")
            with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mapped:
                yield mapped  # a blank file fails the parse, and load_json then names it empty
    except FileNotFoundError:
        raise input_error(path, None, "file not found") from None
    except IsADirectoryError:
        raise input_error(path, None, "is a directory, expected a COCO instances JSON file") from None


def _int_column(rows: list, key: str, path: str | Path, section: str) -> np.ndarray:
    """One integer field of every object in ``rows``; a missing or non-integer value is an error."""
    try:
        values = [row[key] for row in rows]
        if all(type(v) is int for v in values):
            return np.array(values, dtype=np.int64)
    except (KeyError, TypeError, OverflowError):
        pass
    for i, row in enumerate(rows):  # the slow walk that names the first bad value
        if not isinstance(row, dict):
            raise input_error(path, f"{section}[{i}]", "expected an object")
        if key not in row:
            raise input_error(path, f"{section}[{i}].{key}", "missing field")
        value = row[key]
        if type(value) is not int or not -(2**63) <= value < 2**63:
            raise input_error(path, f"{section}[{i}].{key}", f"expected an integer, got {value!r}")
    return np.array([row[key] for row in rows], dtype=np.int64)


def _check_categories(categories: object, path: str | Path) -> None:
    """Class ids that COCO defines must carry COCO's name: useful classes are looked up by id."""
    if not isinstance(categories, list):
        raise input_error(path, "categories", "expected a list")
    coco = category_by_id()
    for i, cat in enumerate(categories):
        if not isinstance(cat, dict) or "id" not in cat:
            raise input_error(path, f"categories[{i}]", "expected an object with an id")
        known = coco.get(cat["id"]) if type(cat["id"]) is int else None
        if known is not None and "name" in cat and cat["name"] != known["name"]:
            raise input_error(
                path,
                f"categories[{i}].name",
                f"class id {cat['id']} is {known['name']!r} in COCO, got {cat['name']!r}",
            )


def _count_pairs(image_index: np.ndarray, category: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distinct (image, class) pairs with their object counts, sorted by image then class."""
    order = np.lexsort((category, image_index))
    image_index, category = image_index[order], category[order]
    new_pair = np.ones(image_index.size, dtype=bool)
    new_pair[1:] = (image_index[1:] != image_index[:-1]) | (category[1:] != category[:-1])
    starts = np.flatnonzero(new_pair)
    counts = np.diff(np.append(starts, image_index.size))
    return image_index[starts], category[starts], counts.astype(np.int64)
