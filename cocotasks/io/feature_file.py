"""The feature cache file (HDF5): one backbone vector per COCO annotation id, per detection and per image.

Layout (``FORMAT`` = ``cocotasks-features/1``)::

    attrs: format, backbone, weights, weights_sha256, crop_size, feature_dim
    objects/ids          (n,)    int64    COCO annotation ids
    objects/image_ids    (n,)    int64
    objects/features     (n, D)  float32  (float16 accepted)
    detections/ids       (m,)    int64    position of the detection in the COCO results file it came from
    detections/image_ids (m,)    int64
    detections/boxes     (m, 4)  float64  [x, y, w, h]: a detection's vector is found by image and box
    detections/features  (m, D)  float32
    images/ids           (k,)    int64    COCO image ids (optional: files of older versions lack it)
    images/image_ids     (k,)    int64    the same ids
    images/features      (k, D)  float32  the backbone on the whole image (its box [0, 0, W, H] cropped as
                                          an object's), for the scene transformer's image token
    progress/image_ids, progress/done     (written by ``cocotasks features``; absent = complete)

Contiguous, uncompressed feature datasets are memory-mapped when read. A detection is looked up by
its image and box (a crop depends on nothing else), so one file serves a filtered detections file,
or several detection sets whose boxes it holds.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import cached_property
from pathlib import Path

import h5py
import numpy as np
import pandas as pd

from cocotasks.io.atomic import atomic_path
from cocotasks.io.errors import input_error

FORMAT = "cocotasks-features/1"


@dataclass(frozen=True)
class FeatureTag:
    """What produced a cache: the features of two caches are comparable only when the tags match."""

    backbone: str
    weights: str
    weights_sha256: str
    crop_size: int
    feature_dim: int

    def to_attrs(self) -> dict:
        """The tag as HDF5 attributes (with the format name)."""
        return {"format": FORMAT, **asdict(self)}

    @classmethod
    def from_attrs(cls, attrs: h5py.AttributeManager, path: str | Path) -> FeatureTag:
        """Read and check the tag of a cache file."""
        if attrs.get("format") != FORMAT:
            raise input_error(path, "attrs.format", f"expected {FORMAT!r}, got {attrs.get('format')!r}")
        values = {}
        for name, kind in (("backbone", str), ("weights", str), ("weights_sha256", str),
                           ("crop_size", int), ("feature_dim", int)):
            if name not in attrs:
                raise input_error(path, f"attrs.{name}", "missing attribute")
            values[name] = kind(attrs[name])
        return cls(**values)

    def describe(self) -> str:
        """One-line summary, for messages."""
        return (f"{self.backbone} ({self.weights}, sha256 {self.weights_sha256[:12]}), "
                f"crop {self.crop_size}px, {self.feature_dim}-d")


def _load_matrix(path: Path, dataset: h5py.Dataset) -> np.ndarray:
    """Memory-map a contiguous dataset; read anything else into memory."""
    offset = dataset.id.get_offset()
    if offset is not None and dataset.chunks is None and dataset.compression is None:
        return np.memmap(path, dtype=dataset.dtype, mode="r", offset=offset, shape=dataset.shape)
    return dataset[...]


class FeatureCache:
    """A cache opened for reading: ids, vectors and the lookup from ids to rows."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise input_error(self.path, None, "feature file not found (make it with `cocotasks features`)")
        try:
            handle = h5py.File(self.path, "r")
        except OSError as exc:
            raise input_error(self.path, None, f"not an HDF5 feature file ({exc})") from None
        with handle:
            self.tag = FeatureTag.from_attrs(handle.attrs, self.path)
            if "progress" in handle and not handle["progress/done"][...].all():
                missing = int((handle["progress/done"][...] == 0).sum())
                raise input_error(self.path, "progress", f"incomplete: {missing} images lack features; "
                                  "rerun the same `cocotasks features` command to finish it")
            self.object_ids, self.object_features = self._group(handle, "objects")
            self.detection_ids, self.detection_features = self._group(handle, "detections")
            self.detection_boxes = handle["detections/boxes"][...] if "detections" in handle else None
            self.detection_image_ids = (handle["detections/image_ids"][...].astype(np.int64)
                                        if "detections" in handle else None)
            self.image_ids, self.image_features = self._group(handle, "images")

    def _group(self, handle: h5py.File, name: str) -> tuple[np.ndarray | None, np.ndarray | None]:
        if name not in handle:
            return None, None
        for key in ("ids", "features", "boxes") if name == "detections" else ("ids", "features"):
            if key not in handle[name]:
                raise input_error(self.path, f"{name}/{key}", "missing dataset")
        ids = handle[f"{name}/ids"][...].astype(np.int64)
        features = _load_matrix(self.path, handle[f"{name}/features"])
        if features.ndim != 2 or features.shape != (len(ids), self.tag.feature_dim):
            raise input_error(self.path, f"{name}/features", f"expected shape ({len(ids)}, "
                              f"{self.tag.feature_dim}), got {features.shape}")
        return ids, features

    def object_rows(self, ann_ids: np.ndarray, where: str | Path) -> np.ndarray:
        """Rows of the given annotation ids; ids without a vector are an error."""
        return self._rows(self.object_ids, ann_ids, "objects", where)

    def detection_rows(self, image_ids: np.ndarray, boxes: np.ndarray, where: str | Path) -> np.ndarray:
        """Rows of the detections with these images and ``[x, y, w, h]`` boxes; one without a vector is an error."""
        if self.detection_ids is None:
            raise input_error(self.path, "detections", f"no detections features (needed for {where}); "
                              "run `cocotasks features --detections`")
        held, held_rows = self._detection_index
        found = held.get_indexer(detection_keys(image_ids, boxes))
        rows = np.where(found >= 0, held_rows[found], -1)
        missing = rows < 0
        if missing.any():
            i = int(np.flatnonzero(missing)[0])
            raise input_error(self.path, "detections/boxes", f"{int(missing.sum())} detections of {where} have no "
                              f"vector (e.g. image {int(image_ids[i])} box {np.asarray(boxes[i]).tolist()}); add them "
                              "with `cocotasks features --detections` into the same --out")
        return rows.astype(np.int64)

    @cached_property
    def _detection_index(self) -> tuple[pd.Index, np.ndarray]:
        """The held detections' (image, box) keys, each once, and their rows (built once per file)."""
        held = detection_keys(self.detection_image_ids, self.detection_boxes)
        first = ~held.duplicated()  # equal boxes of one image have equal crops: the first one's vector
        return held[first], np.flatnonzero(first)

    def image_rows(self, image_ids: np.ndarray, where: str | Path) -> np.ndarray | None:
        """Rows of the given images' whole-image vectors; None when the file has none (an older file)."""
        return None if self.image_ids is None else self._rows(self.image_ids, image_ids, "images", where)

    def _rows(self, have: np.ndarray | None, wanted: np.ndarray, group: str, where: str | Path) -> np.ndarray:
        if have is None:
            raise input_error(self.path, group, f"no {group} features (needed for {where}); "
                              f"run `cocotasks features`{' --detections' if group == 'detections' else ''}")
        order = np.argsort(have, kind="stable")
        pos = np.searchsorted(have, wanted, sorter=order).clip(0, len(have) - 1)
        rows = order[pos]
        missing = have[rows] != wanted
        if missing.any():
            raise input_error(self.path, f"{group}/ids", f"{int(missing.sum())} {group} of {where} have no "
                              f"vector (e.g. id {int(wanted[missing][0])})")
        return rows.astype(np.int64)

    def check_tag(self, expected: FeatureTag, context: str) -> None:
        """Refuse a cache whose tag differs from ``expected`` (the features a model was trained on)."""
        if self.tag != expected:
            raise input_error(self.path, "attrs", f"features are {self.tag.describe()}, but {context} "
                              f"expects {expected.describe()}")


def detection_keys(image_ids: np.ndarray, boxes: np.ndarray) -> pd.MultiIndex:
    """(image, x, y, w, h) of each detection: what a detection's vector is looked up by."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    return pd.MultiIndex.from_arrays([np.asarray(image_ids, dtype=np.int64), *boxes.T])


def write_feature_file(path: str | Path, tag: FeatureTag, object_ids: np.ndarray, object_image_ids: np.ndarray,
                       object_features: np.ndarray, detection_ids: np.ndarray | None = None,
                       detection_image_ids: np.ndarray | None = None, detection_boxes: np.ndarray | None = None,
                       detection_features: np.ndarray | None = None, image_ids: np.ndarray | None = None,
                       image_features: np.ndarray | None = None) -> None:
    """Write a complete cache in one go (features computed elsewhere, synthetic features, tests)."""
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as handle:
        handle.attrs.update(tag.to_attrs())
        groups = {"objects": (object_ids, object_image_ids, None, object_features)}
        if detection_ids is not None:
            groups["detections"] = (detection_ids, detection_image_ids, detection_boxes, detection_features)
        if image_ids is not None:
            groups["images"] = (image_ids, image_ids, None, image_features)
        for name, (ids, image_ids, boxes, features) in groups.items():
            group = handle.create_group(name)
            group["ids"] = np.asarray(ids, dtype=np.int64)
            group["image_ids"] = np.asarray(image_ids, dtype=np.int64)
            if boxes is not None:
                group["boxes"] = np.asarray(boxes, dtype=np.float64)
            group["features"] = np.asarray(features, dtype=np.float32)
