"""Load a COCO-Tasks dataset folder (released or positives-only format) and raw votes into frames."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from pandas.api.types import union_categoricals

from cocotasks.errors import CocoTasksError, input_error
from cocotasks.io.objects import label_column, object_table, read_split
from cocotasks.io.positives_only import dataset_files, preferred_objects
from cocotasks.io.task_files import task_file_path
from cocotasks.io.votes import VOTE_COLUMNS, read_votes_frame

SPLITS = ("train", "test")
OBJECT_COLUMNS = ["task", "split", "image_id", "ann_id", "coco_category_id", "preferred"]
VOTE_KEYS = ["task", "image_id", "annotator", "ann_id"]
OBJECT_KEYS = ["task", "image_id", "ann_id"]
IMAGE_KEYS = ["task", "image_id"]


@dataclass
class Dataset:
    """One dataset folder read once: long frames of (task, object) rows and of (task, image) rows.

    ``objects`` has one row per object and task (``preferred`` 1/0); in the positives-only format
    only preferred objects are present (``complete`` is False).
    """

    directory: Path
    format: str
    splits: list[str]
    tasks: list[int]
    objects: pd.DataFrame
    images: pd.DataFrame

    @property
    def complete(self) -> bool:
        """Whether non-preferred objects are present (released format)."""
        return self.format == "released"


def load_dataset(directory: str | Path, splits: Sequence[str] | None = None) -> Dataset:
    """Read the task files of ``splits`` (default: every split present) in either format."""
    directory = Path(directory)
    if not directory.is_dir():
        raise input_error(directory, None, "annotations folder not found")
    fmt, found = dataset_files(directory)
    present = [s for s in SPLITS if any(sp == s for _, sp in found)]
    wanted = list(splits) if splits else present
    unknown = [s for s in wanted if s not in SPLITS]
    if unknown:
        raise input_error(directory, None, f"unknown split(s) {unknown}; expected train and/or test")
    absent = [s for s in wanted if s not in present]
    if absent:
        raise input_error(directory, None, f"no task files for split(s) {absent} ({fmt} format)")
    tasks = sorted({t for t, sp in found if sp in wanted})
    if fmt == "released":
        return _load_released(directory, wanted, tasks, found)
    return _load_positives_only(directory, wanted, tasks, found)


def _load_released(directory: Path, splits: list[str], tasks: list[int], found: dict) -> Dataset:
    objects, images = [], []
    for split in splits:
        task_data = read_split(directory, split, tasks, files=found)
        for task, data in task_data.items():
            ids = [img["id"] for img in data["images"]]
            _require_images(task_file_path(directory, task, split), task, ids)
            images.append(pd.DataFrame({"task": task, "split": split, "image_id": ids}))
        table = object_table(task_data)
        for task in tasks:
            labels = table[label_column(task)]
            rows = table.loc[labels.notna(), ["image_id", "ann_id", "coco_category_id"]]
            objects.append(rows.assign(task=task, split=split, preferred=labels[labels.notna()].astype("int8")))
    return Dataset(directory, "released", splits, tasks, _frame(objects), _image_frame(images))


def _load_positives_only(directory: Path, splits: list[str], tasks: list[int], found: dict) -> Dataset:
    objects, images = [], []
    for split in splits:
        missing = [t for t in tasks if (t, split) not in found]
        if missing:
            raise input_error(directory, None, f"missing coco_task_{split}{{t}}.json files for tasks {missing}")
        preferred, image_ids = preferred_objects(directory, split, files=("positives-only", found))
        for (task, sp), ids in image_ids.items():
            _require_images(found[(task, sp)], task, ids)
            images.append(pd.DataFrame({"task": task, "split": sp, "image_id": ids}))
        objects.append(preferred.assign(preferred=1))
    return Dataset(directory, "positives-only", splits, tasks, _frame(objects), _image_frame(images))


def _require_images(path: Path, task: int, image_ids: list[int]) -> None:
    if not image_ids:
        raise input_error(path, "images", f"task {task} has no images")


def _frame(parts: list[pd.DataFrame]) -> pd.DataFrame:
    frame = pd.concat(parts, ignore_index=True)[OBJECT_COLUMNS]
    frame = frame.astype({"task": "int64", "image_id": "int64", "coco_category_id": "int64", "preferred": "int8"})
    return frame.sort_values(["task", "image_id", "ann_id"], ignore_index=True)


def _image_frame(parts: list[pd.DataFrame]) -> pd.DataFrame:
    return pd.concat(parts, ignore_index=True).astype({"task": "int64", "image_id": "int64"})


def load_votes(paths: Sequence[str | Path], dataset: Dataset) -> pd.DataFrame:
    """Read one or more raw-votes files and check them against ``dataset``.

    Returns one row per vote (``task, image_id, annotator, ann_id, vote``). Votes on images or
    objects absent from the annotations, the same vote twice (in one file or two), and annotators who
    voted on only part of the objects the image's other annotators voted on are errors. The checks
    work on integer codes: each vote's row in ``dataset.objects`` and its annotator's code.
    """
    frames = [read_votes_frame(path) for path in paths]
    names = [str(p) for p in paths]
    if not sum(len(f) for f in frames):
        raise input_error(names[0], None, "no votes")
    source = np.repeat(np.arange(len(frames)), [len(f) for f in frames])
    votes = pd.DataFrame({c: np.concatenate([f[c].to_numpy() for f in frames]) for c in VOTE_COLUMNS
                          if c != "annotator"})
    votes.insert(2, "annotator", union_categoricals([f["annotator"] for f in frames]))
    where = _Where(votes, names, source)
    obj = _object_rows(votes, dataset, where)
    annotator = votes["annotator"].cat.codes.to_numpy().astype(np.int64)
    n_annotators = len(votes["annotator"].cat.categories)
    pair = obj * n_annotators + annotator
    dup = pd.Series(pair).duplicated().to_numpy()
    if dup.any():
        row = int(np.argmax(dup))
        earlier = source[int(np.argmax(pair == pair[row]))]
        problem = ("appears twice in this file" if earlier == source[row]
                   else f"also appears in an earlier votes file ({names[earlier]})")
        raise where.error(row, VOTE_KEYS, f"this annotator's vote on this object {problem}")
    _check_coverage(_image_groups(dataset.objects), obj, annotator, n_annotators, where)
    return votes


class _Where:
    """Turns a vote's row number into a one-line error naming its file and its keys."""

    def __init__(self, votes: pd.DataFrame, names: list[str], source: np.ndarray):
        self.votes, self.names, self.source = votes, names, source

    def error(self, row: int, fields: Sequence[str], problem: str) -> CocoTasksError:
        values = self.votes.iloc[row]
        return input_error(self.names[self.source[row]], ".".join(str(values[f]) for f in fields), problem)


def _codes(values: np.ndarray, uniques: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position of each value in sorted ``uniques`` and whether it is there."""
    at = np.searchsorted(uniques, values).clip(0, max(len(uniques) - 1, 0))
    return at, uniques[at] == values if len(uniques) else np.zeros(len(values), dtype=bool)


def _packed_keys(frame: pd.DataFrame, reference: pd.DataFrame, columns: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """One int64 per row of ``frame`` for its ``columns``, ordered as the rows of sorted ``reference``;
    plus whether every value occurs in ``reference``."""
    key, found = np.zeros(len(frame), dtype=np.int64), np.ones(len(frame), dtype=bool)
    for column in columns:
        uniques = np.sort(pd.unique(reference[column].to_numpy()))
        at, hit = _codes(frame[column].to_numpy(), uniques)
        key, found = key * len(uniques) + at, found & hit
    return key, found


def _object_rows(votes: pd.DataFrame, dataset: Dataset, where: _Where) -> np.ndarray:
    """The row of ``dataset.objects`` each vote is on; votes on anything the annotations lack are errors."""
    unknown_task = ~np.isin(votes["task"].to_numpy(), dataset.tasks)
    if unknown_task.any():
        row = int(np.argmax(unknown_task))
        task = votes["task"].iat[row]
        raise where.error(row, ["task"], f"votes for task {task}, which the annotations ({dataset.directory}) lack")
    objects = dataset.objects
    object_keys, _ = _packed_keys(objects, objects, OBJECT_KEYS)
    keys, found = _packed_keys(votes, objects, OBJECT_KEYS)
    at, hit = _codes(keys, object_keys)
    known = found & hit
    if not known.all():
        image_keys, _ = _packed_keys(dataset.images, dataset.images, IMAGE_KEYS)
        vote_images, image_found = _packed_keys(votes, dataset.images, IMAGE_KEYS)
        image_known = image_found & _codes(vote_images, np.sort(image_keys))[1]
        if not image_known.all():
            row = int(np.argmax(~image_known))
            task, image = votes["task"].iat[row], votes["image_id"].iat[row]
            raise where.error(row, IMAGE_KEYS, f"image {image} is not among task {task}'s images "
                              f"in splits {dataset.splits} of {dataset.directory}")
        row = int(np.argmax(~known))
        task, image, ann = (votes[c].iat[row] for c in OBJECT_KEYS)
        raise where.error(row, VOTE_KEYS, f"object {ann} is not in task {task}'s annotations of image "
                          f"{image} ({dataset.format} format)")
    return at


def _image_groups(objects: pd.DataFrame) -> np.ndarray:
    """For each row of the sorted object frame, the number of its (task, image)."""
    task, image = objects["task"].to_numpy(), objects["image_id"].to_numpy()
    change = np.ones(len(objects), dtype=bool)
    change[1:] = (task[1:] != task[:-1]) | (image[1:] != image[:-1])
    return np.cumsum(change) - 1


def _check_coverage(object_group: np.ndarray, obj: np.ndarray, annotator: np.ndarray, n_annotators: int,
                    where: _Where) -> None:
    """Every annotator of an image voted on every object that any annotator of that image voted on.

    ``object_group`` is each object's (task, image) number, ``obj`` and ``annotator`` each vote's
    object row and annotator code (no vote twice).
    """
    voted_on = np.bincount(obj, minlength=len(object_group)) > 0
    offered = np.bincount(object_group[voted_on], minlength=int(object_group.max()) + 1)
    codes, pairs = pd.factorize(object_group[obj] * n_annotators + annotator)  # pairs in order of first vote
    voted = np.bincount(codes)
    short = np.flatnonzero(voted < offered[pairs // n_annotators])
    if len(short):
        pair = short[0]
        raise where.error(int(np.argmax(codes == pair)), ["task", "image_id", "annotator"],
                          f"annotator voted on {voted[pair]} of the {offered[pairs[pair] // n_annotators]} "
                          "objects the image's annotators voted on (partial coverage)")
