"""Load a COCO-Tasks dataset folder (released or positives-only format) and raw votes into frames."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from cocotasks.errors import input_error
from cocotasks.io.objects import label_column, object_table, read_split
from cocotasks.io.positives_only import dataset_format, find_positives_only_files, preferred_objects
from cocotasks.io.task_files import find_task_files, task_file_path
from cocotasks.io.votes import read_votes, votes_frame

SPLITS = ("train", "test")
OBJECT_COLUMNS = ["task", "split", "image_id", "ann_id", "coco_category_id", "preferred"]
VOTE_KEYS = ["task", "image_id", "annotator", "ann_id"]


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
    fmt = dataset_format(directory)
    found = find_task_files(directory) if fmt == "released" else find_positives_only_files(directory)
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
        return _load_released(directory, wanted, tasks)
    return _load_positives_only(directory, wanted, tasks, found)


def _load_released(directory: Path, splits: list[str], tasks: list[int]) -> Dataset:
    objects, images = [], []
    for split in splits:
        task_data = read_split(directory, split, tasks)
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
        preferred, image_ids = preferred_objects(directory, split)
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
    objects absent from the annotations, the same vote in two files, and annotators who voted on
    only part of the objects the image's other annotators voted on are errors.
    """
    frames = []
    for number, path in enumerate(paths):
        frame = votes_frame(read_votes(path))
        frames.append(frame.assign(source=number))
    votes = pd.concat(frames, ignore_index=True)
    votes["annotator"] = votes["annotator"].astype("category")
    if votes.empty:
        raise input_error(paths[0], None, "no votes")
    names = [str(p) for p in paths]
    _check_duplicates(votes, names)
    _check_known(votes, dataset, names)
    _check_coverage(votes, names)
    return votes.drop(columns="source")


def _where(row: pd.Series, *fields: str) -> str:
    return ".".join(str(row[f]) for f in fields)


def _check_duplicates(votes: pd.DataFrame, names: list[str]) -> None:
    dup = votes.duplicated(VOTE_KEYS, keep="first")
    if dup.any():
        row = votes[dup].iloc[0]
        raise input_error(names[row["source"]], _where(row, *VOTE_KEYS),
                          "this annotator's vote on this object also appears in an earlier votes file")


def _check_known(votes: pd.DataFrame, dataset: Dataset, names: list[str]) -> None:
    unknown_task = ~votes["task"].isin(dataset.tasks)
    if unknown_task.any():
        row = votes[unknown_task].iloc[0]
        raise input_error(names[row["source"]], str(row["task"]),
                          f"votes for task {row['task']}, which the annotations ({dataset.directory}) lack")
    keys = votes[["task", "image_id"]].drop_duplicates()
    hit = keys.merge(dataset.images[["task", "image_id"]], how="left", indicator=True)
    if (hit["_merge"] == "left_only").any():
        bad = hit[hit["_merge"] == "left_only"].iloc[0]
        row = votes[(votes["task"] == bad["task"]) & (votes["image_id"] == bad["image_id"])].iloc[0]
        raise input_error(names[row["source"]], _where(row, "task", "image_id"),
                          f"image {row['image_id']} is not among task {row['task']}'s images "
                          f"in splits {dataset.splits} of {dataset.directory}")
    objects = votes[["task", "image_id", "ann_id"]].drop_duplicates()
    hit = objects.merge(dataset.objects[["task", "image_id", "ann_id"]], how="left", indicator=True)
    if (hit["_merge"] == "left_only").any():
        bad = hit[hit["_merge"] == "left_only"].iloc[0]
        row = votes[(votes["task"] == bad["task"]) & (votes["image_id"] == bad["image_id"])
                    & (votes["ann_id"] == bad["ann_id"])].iloc[0]
        raise input_error(names[row["source"]], _where(row, "task", "image_id", "annotator", "ann_id"),
                          f"object {row['ann_id']} is not in task {row['task']}'s annotations of image "
                          f"{row['image_id']} ({dataset.format} format)")


def _check_coverage(votes: pd.DataFrame, names: list[str]) -> None:
    per_image = votes.groupby(["task", "image_id"], sort=False)["ann_id"].nunique().rename("offered")
    per_annotator = votes.groupby(["task", "image_id", "annotator"], sort=False, observed=True).size().rename("voted")
    cover = per_annotator.reset_index().join(per_image, on=["task", "image_id"])
    short = cover[cover["voted"] < cover["offered"]]
    if not short.empty:
        bad = short.iloc[0]
        row = votes[(votes["task"] == bad["task"]) & (votes["image_id"] == bad["image_id"])
                    & (votes["annotator"] == bad["annotator"])].iloc[0]
        raise input_error(names[row["source"]], _where(row, "task", "image_id", "annotator"),
                          f"annotator voted on {bad['voted']} of the {bad['offered']} objects "
                          "the image's annotators voted on (partial coverage)")
