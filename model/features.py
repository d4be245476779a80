"""Compute the feature cache: backbone vectors of every object's (and detection's) crop, and of each whole image.

Images are read and cropped in DataLoader workers; crops go through the backbone in batches of
``batch_size``; each finished image is marked done in the file, so an interrupted run resumes
where it stopped. A file made with another backbone, weights, crop size or object set is refused.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import torch
from torch.utils.data import DataLoader, Dataset
from tqdm import tqdm

from cocotasks.io.detections import check_detection_images
from cocotasks.io.errors import input_error
from cocotasks.io.feature_file import FeatureTag, detection_keys
from cocotasks.io.objects import image_table, object_table, read_split
from cocotasks.io.task_files import find_task_files
from cocotasks.model.backbones import Backbone, load_backbone
from cocotasks.model.crops import crop_objects, normalise, read_rgb
from cocotasks.split import DetectionFile, resolve_image_paths, select_detections

COPY_ROWS = 16_384  # vectors copied per read when a file grows, to bound memory on large files
ID_COLUMNS = {"objects": "ann_id", "detections": "det_id", "images": "image_id"}  # groups, their frames' id column
GROUPS = tuple(ID_COLUMNS)


@dataclass
class Work:
    """What to compute: images, and the objects and detections with their rows in the file."""

    image_ids: np.ndarray
    paths: tuple[Path, ...]
    objects: pd.DataFrame
    detections: pd.DataFrame | None
    whole_images: bool = True  # False for an addition of detections: the images' own vectors are there

    def groups(self) -> dict[str, pd.DataFrame]:
        """The feature file's groups with their rows: ``objects``, ``detections`` (when there are detections) and
        ``images`` (each image once, its box the whole image)."""
        detections = {} if self.detections is None else {"detections": self.detections}
        return {"objects": self.objects, **detections, "images": pd.DataFrame({"image_id": self.image_ids})}


def collect_work(annotations_dir: str | Path, images_dir: str | Path, detections: str | Path | None) -> Work:
    """Every annotation of every task file (train and test), and the detections of those images."""
    splits = sorted({split for _, split in find_task_files(annotations_dir)})
    if not splits:
        raise input_error(annotations_dir, None, "no task_*_{train,test}.json files")
    tables = [read_split(annotations_dir, s) for s in splits]
    objects = pd.concat([object_table(t) for t in tables]).drop_duplicates("ann_id")
    per_split = {s: image_table(t)[["image_id", "file_name"]] for s, t in zip(splits, tables, strict=True)}
    images = pd.concat(per_split.values()).drop_duplicates("image_id")
    dets = None
    if detections is not None:
        file = DetectionFile.read(detections)
        ids = {s: set(per_split[s]["image_id"]) if s in per_split else set() for s in ("train", "test")}
        check_detection_images(detections, file.frame, ids["test"], ids["train"])
        dets = select_detections(file, images["image_id"].to_numpy())
        dets = dets.rename(columns={"object_id": "det_id"})
    used = set(objects["image_id"]) | (set(dets["image_id"]) if dets is not None else set())
    images = images[images["image_id"].isin(used)].sort_values("image_id", ignore_index=True)
    objects = objects.sort_values("ann_id", ignore_index=True)
    paths = resolve_image_paths(images_dir, images["file_name"].tolist())
    return Work(images["image_id"].to_numpy(np.int64), paths, objects, dets)


class ImageCrops(Dataset):
    """Item k: crops of image k's objects, detections and whole image, and their rows in the feature file."""

    def __init__(self, work: Work, pending: np.ndarray, crop_size: int) -> None:
        self.work, self.pending, self.crop_size = work, pending, crop_size
        self.by_image = {
            "objects": {i: g.index.to_numpy() for i, g in work.objects.groupby("image_id")},
            "detections": {} if work.detections is None else
            {i: g.index.to_numpy() for i, g in work.detections.groupby("image_id")},
        }

    def __len__(self) -> int:
        return len(self.pending)

    def __getitem__(self, k: int) -> dict:
        index = int(self.pending[k])
        image_id, path = int(self.work.image_ids[index]), self.work.paths[index]
        image = read_rgb(str(path))
        item = {"index": index, "error": None if image is not None else f"{path}: cannot decode the image"}
        for group in ("objects", "detections"):
            rows = self.by_image[group].get(image_id, np.zeros(0, dtype=np.int64))
            frame = self.work.objects if group == "objects" else self.work.detections
            boxes = frame.loc[rows, ["x", "y", "w", "h"]].to_numpy() if len(rows) else np.zeros((0, 4))
            item[group] = rows
            item[f"{group}_crops"] = crop_objects(image, boxes, self.crop_size) if image is not None else None
        item["images"] = np.array([index]) if self.work.whole_images else np.zeros(0, dtype=np.int64)
        if image is not None and self.work.whole_images:
            height, width = image.shape[:2]
            item["images_crops"] = crop_objects(image, np.array([[0.0, 0.0, width, height]]), self.crop_size)
        return item


def _as_is(item: dict) -> dict:
    return item


def create_file(out: Path, tag: FeatureTag, work: Work) -> None:
    with h5py.File(out, "w") as handle:
        handle.attrs.update(tag.to_attrs())
        for name, frame in work.groups().items():
            group = handle.create_group(name)
            group["ids"] = frame[ID_COLUMNS[name]].to_numpy(np.int64)
            group["image_ids"] = frame["image_id"].to_numpy(np.int64)
            if name == "detections":
                group["boxes"] = frame[["x", "y", "w", "h"]].to_numpy(np.float64)
            space = h5py.h5s.create_simple((len(frame), tag.feature_dim))
            plist = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
            plist.set_alloc_time(h5py.h5d.ALLOC_TIME_EARLY)
            h5py.h5d.create(group.id, b"features", h5py.h5t.IEEE_F32LE, space, plist)
        handle["progress/image_ids"] = work.image_ids
        handle["progress/done"] = np.zeros(len(work.image_ids), dtype=np.uint8)


def open_existing(out: Path, tag: FeatureTag, work: Work) -> np.ndarray:
    """Check that ``out`` was started for the same backbone and objects; return its done flags."""
    try:
        handle = h5py.File(out, "r")
    except OSError as exc:
        raise input_error(out, None, f"exists but is not a feature file ({exc}); remove it or pick another") from None
    with handle:
        found = FeatureTag.from_attrs(handle.attrs, out)
        if found != tag:
            raise input_error(out, "attrs", f"holds {found.describe()}, not {tag.describe()}; use another --out")
        if "images" not in handle:
            raise input_error(out, "images", "has no whole-image features (an older file); use another --out")
        same = np.array_equal(handle["objects/ids"][...], work.objects["ann_id"].to_numpy()) and \
            ("detections" in handle) == (work.detections is not None) and \
            np.array_equal(handle["progress/image_ids"][...], work.image_ids)
        if same and work.detections is not None:
            same = np.array_equal(handle["detections/ids"][...], work.detections["det_id"].to_numpy())
        if not same or "progress" not in handle:
            raise input_error(out, "objects/ids", "was made for other objects or detections; use another --out")
        return handle["progress/done"][...]


def _forward(backbone: Backbone, crops: torch.Tensor, batch_size: int, device: str) -> np.ndarray:
    outputs = []
    for start in range(0, len(crops), batch_size):
        piece = normalise(crops[start:start + batch_size].to(device, non_blocking=True), backbone.mean, backbone.std)
        outputs.append(backbone.module(piece).float().cpu())
    return torch.cat(outputs).numpy()


def _write(handle: h5py.File, buffer: list[dict], backbone: Backbone, batch_size: int, device: str) -> None:
    """Compute the buffered images' features, write them, then mark those images done."""
    for group in GROUPS:
        crops = [item[f"{group}_crops"] for item in buffer if len(item[group])]
        if not crops:
            continue
        rows = np.concatenate([item[group] for item in buffer if len(item[group])])
        values = _forward(backbone, torch.cat(crops), batch_size, device)
        order = np.argsort(rows)
        handle[f"{group}/features"][rows[order]] = values[order]
    done = handle["progress/done"]
    for index in sorted(item["index"] for item in buffer):
        done[index] = 1
    handle.flush()


def prepare(annotations_dir: str | Path, images_dir: str | Path, weights: str, detections: str | Path | None,
            crop_size: int, pretrained: bool, device: str) -> tuple[Work, Backbone, FeatureTag]:
    """The work, the backbone (in eval mode on ``device``) and the tag its file will carry."""
    work = collect_work(annotations_dir, images_dir, detections)
    backbone = load_backbone(weights, pretrained)
    backbone.module.eval().to(device)
    return work, backbone, FeatureTag(backbone.name, backbone.weights, backbone.weights_sha256, crop_size, backbone.dim)


def fill(out: Path, tag: FeatureTag, work: Work, backbone: Backbone, device: str, batch_size: int, workers: int,
         progress: bool) -> int:
    """Create (or finish) the feature file ``out`` of ``work``, adding the detections a complete file lacks;
    returns the number of images computed."""
    if not out.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
        create_file(out, tag, work)
    computed = 0
    while True:
        todo, done = _plan(out, tag, work)
        pending = np.flatnonzero(done == 0)
        if not len(pending):
            return computed
        _compute(out, tag, todo, pending, backbone, device, batch_size, workers, progress)
        computed += len(pending)


def _compute(out: Path, tag: FeatureTag, work: Work, pending: np.ndarray, backbone: Backbone, device: str,
             batch_size: int, workers: int, progress: bool) -> None:
    """Compute the vectors of ``work``'s ``pending`` images into ``out``, marking each image done."""
    loader = DataLoader(ImageCrops(work, pending, tag.crop_size), batch_size=None, shuffle=False,
                        collate_fn=_as_is, num_workers=workers, pin_memory=device.startswith("cuda"))
    with h5py.File(out, "r+") as handle, torch.inference_mode():
        buffer, buffered = [], 0
        for item in tqdm(loader, total=len(pending), desc="features", unit="img", disable=not progress):
            if item["error"]:
                raise input_error(item["error"].split(": ")[0], None, "cannot decode the image")
            buffer.append(item)
            buffered += len(item["objects"]) + len(item["detections"]) + 1
            if buffered >= batch_size:
                _write(handle, buffer, backbone, batch_size, device)
                buffer, buffered = [], 0
        if buffer:
            _write(handle, buffer, backbone, batch_size, device)


def _plan(out: Path, tag: FeatureTag, work: Work) -> tuple[Work, np.ndarray]:
    """What ``out`` still needs: its unfinished images (as started, or as an addition of detections), or, when
    complete, the detections of ``work`` whose image and box it lacks, added as rows to compute."""
    with h5py.File(out, "r") as handle:
        adding = "progress" in handle and ADDED_FROM in handle["progress"].attrs
        complete = "progress" in handle and handle["progress/done"][...].all()
    if not adding and not complete:
        return work, open_existing(out, tag, work)
    with h5py.File(out, "r") as handle:
        if FeatureTag.from_attrs(handle.attrs, out) != tag or \
                not np.array_equal(handle["objects/ids"][...], work.objects["ann_id"].to_numpy()):
            return work, open_existing(out, tag, work)  # refuses, naming what differs
        if adding and not complete:
            return _added_work(handle, work), handle["progress/done"][...]
        held = ((handle["detections/image_ids"][...], handle["detections/boxes"][...]) if "detections" in handle
                else (np.zeros(0, np.int64), np.zeros((0, 4))))
    if work.detections is None:
        return work, np.ones(len(work.image_ids), dtype=np.uint8)
    wanted = work.detections
    keys = detection_keys(wanted["image_id"], wanted[["x", "y", "w", "h"]])
    lacking = wanted[~keys.isin(detection_keys(*held)) & ~keys.duplicated()]
    if not len(lacking):
        return work, np.ones(len(work.image_ids), dtype=np.uint8)
    with h5py.File(out, "r+") as handle:
        _append_rows(handle, tag, lacking)
        return _added_work(handle, work), handle["progress/done"][...]


ADDED_FROM = "detections_added_from"  # progress attribute: the first detection row of an addition


def _append_rows(handle: h5py.File, tag: FeatureTag, rows: pd.DataFrame) -> None:
    """Extend the detections group of a complete file by ``rows`` (vectors to compute) and make its progress
    the images of those rows; the vectors already there are copied, not recomputed."""
    old = handle.get("detections")
    start = 0 if old is None else len(old["ids"])
    group = handle.create_group("detections_grown")
    columns = {"ids": rows["det_id"].to_numpy(np.int64), "image_ids": rows["image_id"].to_numpy(np.int64),
               "boxes": rows[["x", "y", "w", "h"]].to_numpy(np.float64)}
    for key, column in columns.items():
        group[key] = column if old is None else np.concatenate([old[key][...], column])
    features = group.create_dataset("features", (start + len(rows), tag.feature_dim), dtype="<f4")
    for first in range(0, start, COPY_ROWS):
        features[first:first + COPY_ROWS] = old["features"][first:first + COPY_ROWS]
    if old is not None:
        del handle["detections"]
    handle.move("detections_grown", "detections")
    del handle["progress"]
    handle["progress/image_ids"] = np.unique(rows["image_id"].to_numpy(np.int64))
    handle["progress/done"] = np.zeros(len(handle["progress/image_ids"]), dtype=np.uint8)
    handle["progress"].attrs[ADDED_FROM] = start


def _added_work(handle: h5py.File, work: Work) -> Work:
    """The work of an addition of detections: its images, no objects, the added rows (indexed by file row)."""
    image_ids = handle["progress/image_ids"][...]
    start = int(handle["progress"].attrs[ADDED_FROM])
    index = pd.Index(work.image_ids).get_indexer(image_ids)
    if (index < 0).any():
        raise input_error(handle.filename, "progress/image_ids", "an addition of detections on images this run "
                          "does not have was interrupted; rerun it with the same --detections")
    group = handle["detections"]
    boxes = group["boxes"][start:]
    added = pd.DataFrame({"det_id": group["ids"][start:], "image_id": group["image_ids"][start:],
                          "x": boxes[:, 0], "y": boxes[:, 1], "w": boxes[:, 2], "h": boxes[:, 3]},
                         index=np.arange(start, start + len(boxes)))
    return Work(image_ids, tuple(work.paths[i] for i in index), work.objects.iloc[:0], added, whole_images=False)


def extract_features(annotations_dir: str | Path, images_dir: str | Path, weights: str, out: str | Path,
                     device: str = "cpu", detections: str | Path | None = None, crop_size: int = 224,
                     batch_size: int = 64, workers: int = 2, pretrained: bool = True,
                     progress: bool = True) -> int:
    """Fill (or finish) the feature file ``out`` with the backbone of torchvision ``weights``.

    Returns the number of images computed in this run.
    """
    work, backbone, tag = prepare(annotations_dir, images_dir, weights, detections, crop_size, pretrained, device)
    return fill(Path(out), tag, work, backbone, device, batch_size, workers, progress)
