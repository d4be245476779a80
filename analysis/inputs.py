"""Load a COCO-Tasks dataset folder (released or positives-only format) and raw votes into frames."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from cocotasks.io.errors import CocoTasksError, input_error
from cocotasks.io.objects import split_files
from cocotasks.io.positives_only import dataset_files, preferred_objects
from cocotasks.io.task_files import TaskColumns, read_task_columns
from cocotasks.vote_table import VoteTable, read_vote_table

SPLITS = ("train", "test")
OBJECT_COLUMNS = ["task", "split", "image_id", "ann_id", "coco_category_id", "preferred"]
VOTE_KEYS = ["task", "image_id", "annotator", "ann_id"]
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


def load_dataset(directory: str | Path, splits: Sequence[str] | None = None,
                 tasks: Sequence[int] | None = None) -> Dataset:
    """Read the task files of ``splits`` (default: every split present) and ``tasks`` (default: every
    task present) in either format."""
    directory = Path(directory)
    if not directory.is_dir():
        raise input_error(directory, None, "annotations folder not found")
    fmt, found = dataset_files(directory)
    if tasks is not None:
        absent_tasks = [t for t in tasks if not any(t == task for task, _ in found)]
        if absent_tasks:
            raise input_error(directory, None, f"no task files for tasks {absent_tasks} ({fmt} format)")
        found = {key: path for key, path in found.items() if key[0] in tasks}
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
        paths = split_files(directory, split, tasks, files=found)
        columns = {task: read_task_columns(path) for task, path in paths.items()}
        for task, part in columns.items():
            _require_images(paths[task], task, part.image_ids)
        images.append({"task": np.repeat(tasks, [len(part.image_ids) for part in columns.values()]),
                       "image_id": np.concatenate([part.image_ids for part in columns.values()])})
        objects.append(_split_objects(columns))
    return Dataset(directory, "released", splits, tasks, _split_frame(objects, splits, OBJECT_COLUMNS, True),
                   _split_frame(images, splits, ["task", "split", "image_id"], False))


def _split_objects(columns: dict[int, TaskColumns]) -> dict[str, np.ndarray]:
    """The columns of :attr:`Dataset.objects` (but ``split``) of one split's files, one row per (task,
    object); an object in several tasks takes its COCO class from the first task that has it."""
    parts = list(columns.values())
    task = np.repeat(list(columns), [len(part.ann_id) for part in parts])
    image, ann, coco, label = (np.concatenate([getattr(part, c) for part in parts])
                               for c in ("image_id", "ann_id", "coco_category_id", "label"))
    order = np.lexsort((ann, image))  # stable: an object's rows in task order
    image_sorted, ann_sorted = image[order], ann[order]
    first = np.ones(len(order), dtype=bool)
    first[1:] = (image_sorted[1:] != image_sorted[:-1]) | (ann_sorted[1:] != ann_sorted[:-1])
    coco[order] = coco[order][first][np.cumsum(first) - 1]
    return {"task": task, "image_id": image, "ann_id": ann, "coco_category_id": coco, "preferred": label}


def _split_frame(parts: list[dict[str, np.ndarray]], splits: list[str], columns: list[str],
                 by_object: bool) -> pd.DataFrame:
    """One frame of the splits' columns with a ``split`` column, in split order or, ``by_object``,
    stably sorted by (task, image, object)."""
    joined = {c: np.concatenate([part[c] for part in parts]) for c in parts[0]}
    joined["split"] = np.repeat(np.array(splits, dtype=object), [len(part["task"]) for part in parts])
    if by_object:
        rows = np.lexsort((joined["ann_id"], joined["image_id"], joined["task"]))
        joined = {c: values[rows] for c, values in joined.items()}
    return pd.DataFrame({c: joined[c] for c in columns}, copy=False)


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


def _require_images(path: Path, task: int, image_ids: Sequence[int] | np.ndarray) -> None:
    if not len(image_ids):
        raise input_error(path, "images", f"task {task} has no images (leave it out with --tasks)")


def _frame(parts: list[pd.DataFrame]) -> pd.DataFrame:
    frame = pd.concat(parts, ignore_index=True)[OBJECT_COLUMNS]
    frame = frame.astype({"task": "int64", "image_id": "int64", "coco_category_id": "int64", "preferred": "int8"})
    return frame.sort_values(["task", "image_id", "ann_id"], ignore_index=True)


def _image_frame(parts: list[pd.DataFrame]) -> pd.DataFrame:
    return pd.concat(parts, ignore_index=True).astype({"task": "int64", "image_id": "int64"})


def load_votes(paths: Sequence[str | Path], dataset: Dataset, only_its_tasks: bool = False) -> VoteTable:
    """Read one or more raw-votes files into one :class:`VoteTable` (in file order) checked against ``dataset``;
    ``only_its_tasks`` keeps only the votes of ``dataset.tasks`` (the others are otherwise an error).

    Votes on images or objects absent from the annotations, the same vote twice (in two files), and
    annotators who voted on only part of the objects the image's other annotators voted on are errors.
    The checks work on integer codes: each vote's row in ``dataset.objects`` and its annotator's code,
    and, where a whole (task, image, annotator) group shares a key, once per group instead of once per vote.
    """
    parts = [read_vote_table(path) for path in paths]
    if only_its_tasks:
        parts = [part.select(np.isin(part.task, dataset.tasks)) for part in parts]
    names = [str(p) for p in paths]
    counts = [part.n_votes for part in parts]
    if not sum(counts):
        raise input_error(names[0], None, "no votes")
    source = np.repeat(np.arange(len(parts)), counts)
    votes = VoteTable.concat(parts)
    where = _Where(votes, names, source)
    group = _Groups(votes, source)
    obj, object_group = _object_rows(votes, group, dataset, where)
    n_annotators = votes.n_workers
    codes, pairs = pd.factorize(object_group[obj[group.first]] * n_annotators + votes.annotator[group.first])
    if len(pairs) < len(group.first):  # an (image, annotator) in two groups: maybe a vote twice
        _check_duplicates(obj * n_annotators + votes.annotator, source, names, where)
    _check_coverage(object_group, obj, codes, pairs, n_annotators, group, where)
    return votes


class _Groups:
    """The (task, image, annotator) groups of votes, runs in file order: each one's first vote row, number of
    votes, task and image."""

    def __init__(self, votes: VoteTable, source: np.ndarray):
        starts = np.zeros(votes.n_votes, dtype=bool)
        starts[:1] = True
        for column in (source, votes.task, votes.image, votes.annotator):
            starts[1:] |= column[1:] != column[:-1]
        self.first = np.flatnonzero(starts)
        self.size = np.diff(np.append(self.first, votes.n_votes))
        self.task = votes.task[self.first]
        self.image = votes.image[self.first]


class _Where:
    """Turns a vote's row number into a one-line error naming its file and its keys."""

    def __init__(self, votes: VoteTable, names: list[str], source: np.ndarray):
        self.votes, self.names, self.source = votes, names, source

    def error(self, row: int, fields: Sequence[str], problem: str) -> CocoTasksError:
        v = self.votes
        values = {"task": v.task[row], "image_id": v.image[row], "annotator": v.names[v.annotator[row]],
                  "ann_id": v.object[row]}
        return input_error(self.names[self.source[row]], ".".join(str(values[f]) for f in fields), problem)


def _pair_codes(task: np.ndarray, image: np.ndarray, tasks: pd.Index, images: pd.Index) -> np.ndarray:
    """One int64 per (task, image) from their positions in ``tasks`` and ``images``; -1 where absent."""
    t, i = tasks.get_indexer(task), images.get_indexer(image)
    return np.where((t >= 0) & (i >= 0), t * len(images) + i, -1)


def _object_rows(votes: VoteTable, group: _Groups, dataset: Dataset,
                 where: _Where) -> tuple[np.ndarray, np.ndarray]:
    """The row of ``dataset.objects`` each vote is on, and each object row's (task, image) number;
    votes on anything the annotations lack are errors."""
    unknown_task = ~np.isin(group.task, dataset.tasks)
    if unknown_task.any():
        row = int(group.first[np.argmax(unknown_task)])
        task = votes.task[row]
        raise where.error(row, ["task"], f"votes for task {task}, which the annotations ({dataset.directory}) lack")
    objects = dataset.objects
    task, image = objects["task"].to_numpy(), objects["image_id"].to_numpy()
    starts = np.ones(len(objects), dtype=bool)
    starts[1:] = (task[1:] != task[:-1]) | (image[1:] != image[:-1])
    object_group = np.cumsum(starts) - 1  # objects are sorted by (task, image, ann)
    tasks, images = pd.Index(dataset.tasks), pd.Index(np.unique(image))
    segment = pd.Index(_pair_codes(task[starts], image[starts], tasks, images))
    vote_group = np.repeat(segment.get_indexer(_pair_codes(group.task, group.image, tasks, images)),
                           group.size)
    ann_ids, ann_code = np.unique(objects["ann_id"].to_numpy(), return_inverse=True)
    object_key = object_group * len(ann_ids) + ann_code
    vote_ann = pd.Index(ann_ids).get_indexer(votes.object)
    vote_key = vote_group * len(ann_ids) + vote_ann
    if vote_group.min() < 0 or vote_ann.min() < 0:  # an image without objects, an unknown object
        vote_key[(vote_group < 0) | (vote_ann < 0)] = -1
    first = np.ones(len(objects), dtype=bool)  # a (task, image, ann) in two splits: its first row
    first[1:] = object_key[1:] != object_key[:-1]
    at = pd.Index(object_key[first]).get_indexer(vote_key)
    if (at < 0).any():
        _raise_unknown(votes, group, at, dataset, where)
    return np.flatnonzero(first)[at], object_group


def _raise_unknown(votes: VoteTable, group: _Groups, at: np.ndarray, dataset: Dataset, where: _Where) -> None:
    """The error for the first vote on an image or an object the annotations lack."""
    listed = dataset.images
    tasks, images = pd.Index(dataset.tasks), pd.Index(np.unique(listed["image_id"].to_numpy()))
    known = pd.Index(np.unique(_pair_codes(listed["task"].to_numpy(), listed["image_id"].to_numpy(), tasks, images)))
    image_known = known.get_indexer(_pair_codes(group.task, group.image, tasks, images)) >= 0
    if not image_known.all():
        row = int(group.first[np.argmax(~image_known)])
        task, image = votes.task[row], votes.image[row]
        raise where.error(row, IMAGE_KEYS, f"image {image} is not among task {task}'s images "
                          f"in splits {dataset.splits} of {dataset.directory}")
    row = int(np.argmax(at < 0))
    task, image, ann = votes.task[row], votes.image[row], votes.object[row]
    raise where.error(row, VOTE_KEYS, f"object {ann} is not in task {task}'s annotations of image "
                      f"{image} ({dataset.format} format)")


def _check_duplicates(pair: np.ndarray, source: np.ndarray, names: list[str], where: _Where) -> None:
    """No (object, annotator) ``pair`` twice, in one file or across files."""
    dup = pd.Series(pair).duplicated().to_numpy()
    if dup.any():
        row = int(np.argmax(dup))
        earlier = source[int(np.argmax(pair == pair[row]))]
        problem = ("appears twice in this file" if earlier == source[row]
                   else f"also appears in an earlier votes file ({names[earlier]})")
        raise where.error(row, VOTE_KEYS, f"this annotator's vote on this object {problem}")


def _check_coverage(object_group: np.ndarray, obj: np.ndarray, codes: np.ndarray, pairs: np.ndarray,
                    n_annotators: int, group: _Groups, where: _Where) -> None:
    """Every annotator of an image voted on every object that any annotator of that image voted on.

    ``object_group`` is each object's (task, image) number, ``obj`` each vote's object row (no vote
    twice); ``codes`` number each group's (image, annotator) pair in ``pairs`` (in order of first
    vote).
    """
    voted_on = np.bincount(obj, minlength=len(object_group)) > 0
    offered = np.bincount(object_group[voted_on], minlength=int(object_group.max()) + 1)
    voted = np.bincount(codes, weights=group.size).astype(np.int64)
    short = np.flatnonzero(voted < offered[pairs // n_annotators])
    if len(short):
        pair = short[0]
        raise where.error(int(group.first[np.argmax(codes == pair)]), ["task", "image_id", "annotator"],
                          f"annotator voted on {voted[pair]} of the {offered[pairs[pair] // n_annotators]} "
                          "objects the image's annotators voted on (partial coverage)")
