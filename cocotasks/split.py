"""One split as flat per-object arrays: the data contract shared by the GGNN and every baseline.

A :class:`SplitData` holds the candidate objects of one split, grouped by image (images sorted by id,
each image's objects contiguous), as plain numpy arrays of length ``n_objects``:

==================  ==========================  ==================================================
field               shape / dtype               meaning
==================  ==========================  ==================================================
``image_index``     (n,) int64                  row of the object's image in ``image_ids``
``object_ids``      (n,) int64                  COCO annotation id (ground truth) or detection id
                                                (position in the detections file)
``class_ids``       (n,) int64                  COCO class id 1..90 (true class, or detected class)
``boxes_xywh``      (n, 4) float64              box in pixels, COCO ``[x, y, w, h]``
``boxes``           (n, 4) float32              normalised box ``(x/W, y/H, w/W, h/H)``
``scores``          (n,) float32                detection score ``d``; 1 for ground-truth boxes
``labels``          (n, n_tasks) float32        1 preferred, 0 not (0 where unknown)
``member``          (n, n_tasks) bool           the object's image is in that task's list (mask)
``feature_rows``    (n,) int64                  row of the object's vector in ``features``
==================  ==========================  ==================================================

plus per image ``image_ids``, ``image_sizes`` (width, height), ``image_paths`` (None without an images
directory) and ``offsets`` (objects of image ``k`` are ``offsets[k]:offsets[k+1]``). ``features`` is
the whole feature matrix of the cache (memory-mapped where possible) or None (end-to-end fine-tuning,
or models without visual input). ``image_features`` is the cache's matrix of whole-image vectors and
``image_feature_rows`` (n_images,) each image's row in it (both None when the file has none).
``task_files`` (the split's task files: the evaluator's ground truth) and ``detections`` (the
detections file read, None on ground-truth boxes) give ``masks``.
:func:`load_split` builds a split, reading each file once; :meth:`SplitData.with_detections` the same
split on detections, from its task files (as pycocotools' ``loadRes`` on an indexed ground truth);
``cocotasks.model.data`` cuts a split into training batches.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd
from pycocotools import mask as mask_utils

from cocotasks.categories import NUM_CLASS_SLOTS
from cocotasks.io.detections import load_detections
from cocotasks.io.errors import input_error
from cocotasks.io.feature_file import FeatureCache
from cocotasks.io.objects import image_table, label_column, object_table, read_split

DETECTION_MIN_SCORE = 0.02
PREFILTER_MIN_SCORE = 0.1  # pick best class and the ranker keep detections scoring at least this (paper §5)
DETECTIONS_PER_IMAGE = 128


@dataclass(frozen=True)
class DetectionFile:
    """A COCO detections file read once: its path (for messages), its entries (for their masks) and
    their checked frame (see :func:`~cocotasks.io.detections.parse_detections`)."""

    path: Path
    entries: list[dict]
    frame: pd.DataFrame

    @classmethod
    def read(cls, detections: str | Path | DetectionFile, data: bytes | None = None) -> DetectionFile:
        """Read and check the file at ``detections`` (one read already is returned as it is); ``data``: its
        bytes, when the caller has read them already."""
        if isinstance(detections, DetectionFile):
            return detections
        return cls(Path(detections), *load_detections(detections, data))


@dataclass(frozen=True)
class SplitData:
    """Candidate objects of one split, grouped by image (see the module docstring for the fields)."""

    tasks: tuple[int, ...]
    image_ids: np.ndarray
    image_sizes: np.ndarray
    image_paths: tuple[Path, ...] | None
    image_index: np.ndarray
    object_ids: np.ndarray
    class_ids: np.ndarray
    boxes_xywh: np.ndarray
    boxes: np.ndarray
    scores: np.ndarray
    labels: np.ndarray
    member: np.ndarray
    feature_rows: np.ndarray
    features: np.ndarray | None
    source: str = "gt"
    task_files: dict[int, dict] = field(default_factory=dict)
    detections: DetectionFile | None = None
    image_features: np.ndarray | None = None
    image_feature_rows: np.ndarray | None = None

    @property
    def n_objects(self) -> int:
        """Number of candidate objects."""
        return len(self.object_ids)

    @property
    def n_images(self) -> int:
        """Number of images (every image has at least one object)."""
        return len(self.image_ids)

    @functools.cached_property
    def offsets(self) -> np.ndarray:
        """``(n_images + 1,)`` start of each image's objects, and the total at the end."""
        counts = np.bincount(self.image_index, minlength=self.n_images)
        return np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

    @functools.cached_property
    def masks(self) -> list[dict | list | None]:
        """Each candidate's mask, in order: a ground-truth object's as compressed RLE (from ``task_files``),
        a detection's own ``segmentation`` as its file gives it; None where there is none."""
        if self.detections is not None:
            return [self.detections.entries[int(i)].get("segmentation") for i in self.object_ids]
        found = {a["id"]: a["segmentation"] for f in self.task_files.values() for a in f["annotations"]}
        sizes = self.image_sizes[self.image_index]
        return [None if (seg := found.get(int(i))) is None else compressed_rle(seg, int(h), int(w))
                for i, (w, h) in zip(self.object_ids, sizes, strict=True)]

    @property
    def feature_dim(self) -> int | None:
        """Length of a feature vector, None without features."""
        return None if self.features is None else int(self.features.shape[1])

    def task_column(self, task: int) -> int:
        """Column of ``task`` in ``labels`` / ``member``."""
        return self.tasks.index(task)

    def select_images(self, keep: np.ndarray) -> SplitData:
        """The same split restricted to images where the boolean ``keep`` (n_images,) is true."""
        keep = np.asarray(keep, dtype=bool)
        new_index = np.cumsum(keep) - 1
        rows = keep[self.image_index]
        paths = None if self.image_paths is None else tuple(p for p, k in zip(self.image_paths, keep, strict=True) if k)
        return replace(
            self, image_ids=self.image_ids[keep], image_sizes=self.image_sizes[keep], image_paths=paths,
            image_index=new_index[self.image_index[rows]], object_ids=self.object_ids[rows],
            class_ids=self.class_ids[rows], boxes_xywh=self.boxes_xywh[rows], boxes=self.boxes[rows],
            scores=self.scores[rows], labels=self.labels[rows], member=self.member[rows],
            feature_rows=self.feature_rows[rows],
            image_feature_rows=None if self.image_feature_rows is None else self.image_feature_rows[keep])

    def select_tasks(self, tasks: list[int] | tuple[int, ...]) -> SplitData:
        """Keep only the columns of ``tasks`` and the images belonging to at least one of them."""
        cols = [self.task_column(t) for t in tasks]
        narrowed = replace(self, tasks=tuple(tasks), labels=self.labels[:, cols], member=self.member[:, cols],
                           task_files={t: f for t, f in self.task_files.items() if t in tasks})
        in_any = np.zeros(self.n_images, dtype=bool)
        in_any[narrowed.image_index[narrowed.member.any(axis=1)]] = True
        return narrowed.select_images(in_any)

    def with_detections(self, detections: str | Path | DetectionFile, features: FeatureCache | str | Path | None = None,
                        images_dir: str | Path | None = None, min_score: float = DETECTION_MIN_SCORE,
                        top_k: int = DETECTIONS_PER_IMAGE) -> SplitData:
        """The same split (its task files, not read again) with ``detections`` as candidates (see
        :func:`load_split`)."""
        return _build(self.task_files, "", features, detections, images_dir, min_score, top_k)


def compressed_rle(segmentation: list | dict, height: int, width: int) -> dict:
    """A COCO segmentation (polygons, RLE) as one compressed RLE ``{"size": [h, w], "counts": str}``."""
    if isinstance(segmentation, dict) and isinstance(segmentation.get("counts"), str):
        return segmentation
    encoded = mask_utils.frPyObjects(segmentation, height, width)
    rle = mask_utils.merge(encoded) if isinstance(encoded, list) else encoded
    return {"size": [int(v) for v in rle["size"]], "counts": rle["counts"].decode("ascii")}


def resolve_image_paths(images_dir: str | Path, file_names: list[str]) -> tuple[Path, ...]:
    """Find each image in ``images_dir`` or in a folder inside it (``images_dir`` the folder above theirs,
    e.g. ``coco/`` with ``train2014/``)."""
    images_dir = Path(images_dir)
    if not images_dir.is_dir():
        raise input_error(images_dir, None, "images directory not found")
    found: dict[str, Path] = {}
    for folder in [images_dir, *sorted(p for p in images_dir.iterdir() if p.is_dir())]:
        for p in folder.iterdir():
            found.setdefault(p.name, p)
    paths = []
    for name in file_names:
        path = images_dir / name if (images_dir / name).is_file() else found.get(Path(name).name)
        if path is None:
            raise input_error(images_dir, None, f"image {name!r} not found (nor in a folder inside it)")
        paths.append(path)
    return tuple(paths)


def _ground_truth_objects(task_data: dict[int, dict], tasks: list[int], crowd: bool) -> pd.DataFrame:
    objects = object_table(task_data)
    if not crowd:
        objects = objects[objects["iscrowd"] == 0].reset_index(drop=True)
    for t in tasks:
        objects[f"label_{t}"] = objects[label_column(t)].fillna(0).astype(np.float32)
    return objects.rename(columns={"ann_id": "object_id", "coco_category_id": "class_id"}).assign(score=1.0)


def select_detections(detections: str | Path | DetectionFile, image_ids: np.ndarray,
                      min_score: float = DETECTION_MIN_SCORE, top_k: int = DETECTIONS_PER_IMAGE) -> pd.DataFrame:
    """Detections (a file, or one read already) of ``image_ids`` with score > ``min_score``, the ``top_k``
    best per image."""
    file = DetectionFile.read(detections)
    dets = file.frame
    bad = ~dets["category_id"].between(1, NUM_CLASS_SLOTS)
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        raise input_error(file.path, f"[{i}].category_id", f"expected a COCO class id 1..{NUM_CLASS_SLOTS}")
    dets = dets[dets["image_id"].isin(image_ids) & (dets["score"] > min_score)]
    dets = dets.sort_values(["image_id", "score", "det_id"], ascending=[True, False, True])
    dets = dets[dets.groupby("image_id").cumcount() < top_k]
    dets[["w", "h"]] = dets[["w", "h"]].clip(lower=0.0)
    return dets.rename(columns={"det_id": "object_id", "category_id": "class_id"}).reset_index(drop=True)


def load_split(annotations_dir: str | Path, split: str, features: FeatureCache | str | Path | None = None,
               tasks: list[int] | None = None, detections: str | Path | DetectionFile | None = None,
               images_dir: str | Path | None = None, min_score: float = DETECTION_MIN_SCORE,
               top_k: int = DETECTIONS_PER_IMAGE, crowd: bool = True) -> SplitData:
    """Build a split from ``task_{t}_{split}.json`` files and a feature file (opened, or its path).

    Candidates are the ground-truth objects — crowd regions included, as in the authors' training and
    evaluation (``crowd=False`` leaves them out) — or with ``detections`` the detections of the split's
    images with score > ``min_score``, the ``top_k`` best per image (labels then all 0).
    """
    task_files = read_split(annotations_dir, split, tasks)
    return _build(task_files, f"{annotations_dir} ({split})", features, detections, images_dir, min_score, top_k,
                  crowd)


def _build(task_files: dict[int, dict], where: str, features: FeatureCache | str | Path | None,
           detections: str | Path | DetectionFile | None, images_dir: str | Path | None, min_score: float,
           top_k: int, crowd: bool = True) -> SplitData:
    """A split from its task files read already (``where`` names them in messages)."""
    tasks = sorted(task_files)
    images = image_table(task_files)
    file = None if detections is None else DetectionFile.read(detections)
    if file is not None and not where:  # a split given its detections later: messages name the detections
        where = str(file.path)
    objects = (_ground_truth_objects(task_files, tasks, crowd) if file is None
               else select_detections(file, images["image_id"].to_numpy(), min_score, top_k))
    images = images[images["image_id"].isin(objects["image_id"])].reset_index(drop=True)
    image_ids = images["image_id"].to_numpy(np.int64)
    image_index = np.searchsorted(image_ids, objects["image_id"].to_numpy(np.int64))
    sizes = images[["width", "height"]].to_numpy(np.float64)
    xywh = objects[["x", "y", "w", "h"]].to_numpy(np.float64)
    wh = sizes[image_index]
    boxes = (xywh / np.concatenate([wh, wh], axis=1)).astype(np.float32)
    member = images[[label_column(t) for t in tasks]].to_numpy(bool)[image_index]
    labels = (objects[[f"label_{t}" for t in tasks]].to_numpy(np.float32) if file is None
              else np.zeros(member.shape, dtype=np.float32))
    object_ids = objects["object_id"].to_numpy(np.int64)
    matrix, rows = None, np.full(len(objects), -1, dtype=np.int64)
    image_rows = None
    if features is not None:
        cache = features if isinstance(features, FeatureCache) else FeatureCache(features)
        image_rows = cache.image_rows(image_ids, where)
        if file is None:
            rows, matrix = cache.object_rows(object_ids, where), cache.object_features
        else:
            rows = cache.detection_rows(objects["image_id"].to_numpy(np.int64), xywh, str(file.path))
            matrix = cache.detection_features
    paths = None if images_dir is None else resolve_image_paths(images_dir, images["file_name"].tolist())
    return SplitData(
        tasks=tuple(tasks), image_ids=image_ids, image_sizes=sizes, image_paths=paths,
        image_index=image_index.astype(np.int64), object_ids=object_ids,
        class_ids=objects["class_id"].to_numpy(np.int64), boxes_xywh=xywh, boxes=boxes,
        scores=objects["score"].to_numpy(np.float32), labels=labels, member=member,
        feature_rows=rows, features=matrix, source="gt" if file is None else "detections",
        task_files=task_files, detections=file,
        image_features=None if image_rows is None else cache.image_features, image_feature_rows=image_rows)
