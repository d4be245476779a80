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

import numpy as np
from tqdm import tqdm

from cocotasks.categories import category_by_id
from cocotasks.io.errors import input_error
from cocotasks.io.instances import InstanceColumns, decode_instances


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

    The file's columns are decoded and checked by :func:`~cocotasks.io.instances.decode_instances`, straight
    from its mapped pages while another thread hashes them; only the fields it reads are built.
    """
    path = Path(path)
    with tqdm(total=3, desc=f"reading {path.name}", unit="step", disable=None if progress else True) as bar, \
            ThreadPoolExecutor(max_workers=1) as hasher:
        with _mapped(path) as raw:  # the page cache itself: no copy of the file
            digest = hasher.submit(_sha256, raw)  # hashlib lets go of the GIL: hashing overlaps the scan
            bar.update()
            try:
                columns = decode_instances(raw, path, pool_only=True)
            finally:
                sha256 = digest.result()
        bar.update()
        pool = pool_from_columns(columns, path, sha256)
        bar.update()
    return pool


def pool_from_columns(columns: InstanceColumns, path: str | Path, sha256: str = "") -> ImagePool:
    """The pool of an instances file's checked columns; COCO's class ids must carry COCO's names."""
    _check_categories(columns.categories, path)
    order = np.argsort(columns.image_ids, kind="stable")
    sorted_ids = columns.image_ids[order]
    pos = np.searchsorted(sorted_ids, columns.ann_image)
    solid = columns.ann_crowd == 0
    pair_image, pair_category, pair_count = _count_pairs(pos[solid], columns.ann_category[solid])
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


def _check_categories(categories: list[dict], path: str | Path) -> None:
    """Class ids that COCO defines must carry COCO's name: useful classes are looked up by id."""
    coco = category_by_id()
    for i, cat in enumerate(categories):
        if "id" not in cat:
            raise input_error(path, f"categories[{i}]", "expected an object with an id")
        known = coco.get(cat["id"]) if type(cat["id"]) is int else None
        if known is not None and "name" in cat and cat["name"] != known["name"]:
            raise input_error(
                path,
                f"categories[{i}].name",
                f"class id {cat['id']} is {known['name']!r} in COCO, got {cat['name']!r}",
            )


def _count_pairs(image_index: np.ndarray, category: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distinct (image, class) pairs with their object counts, sorted by image then class (one key sorted)."""
    classes = np.unique(category)
    pairs, counts = np.unique(image_index * classes.size + np.searchsorted(classes, category), return_counts=True)
    return pairs // classes.size, classes[pairs % classes.size], counts.astype(np.int64)
