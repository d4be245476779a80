"""Per-split tables built once from the task files: one row per object, one label column per task."""

from __future__ import annotations

from itertools import chain
from pathlib import Path

import numpy as np
import pandas as pd

from cocotasks.io.errors import input_error
from cocotasks.io.task_files import find_task_files, read_task_file

OBJECT_COLUMNS = ["image_id", "ann_id", "coco_category_id", "x", "y", "w", "h", "area", "iscrowd"]


def label_column(task: int) -> str:
    """Name of the label column of ``task`` in an object table."""
    return f"task_{task}"


def read_split(directory: str | Path, split: str, tasks: list[int] | None = None,
               files: dict[tuple[int, str], Path] | None = None) -> dict[int, dict]:
    """Read the task files of one split, ``{task: coco_dict}``; missing files are an error.

    ``files`` is the folder's :func:`find_task_files` when the caller has it already.
    """
    return {t: read_task_file(path) for t, path in split_files(directory, split, tasks, files).items()}


def split_files(directory: str | Path, split: str, tasks: list[int] | None = None,
                files: dict[tuple[int, str], Path] | None = None) -> dict[int, Path]:
    """The task files of one split, ``{task: path}`` (see :func:`read_split`); missing files are an error."""
    found = find_task_files(directory, split) if files is None else files
    wanted = tasks if tasks is not None else sorted(t for t, s in found if s == split)
    if not wanted:
        raise input_error(directory, None, f"no task_*_{split}.json files")
    missing = [t for t in wanted if (t, split) not in found]
    if missing:
        raise input_error(directory, None, f"missing task files for split {split}: tasks {missing}")
    return {t: found[(t, split)] for t in wanted}


def object_table(task_data: dict[int, dict]) -> pd.DataFrame:
    """Join all tasks' objects: one row per (image, object), ``task_{t}`` = 1/0, or <NA> off the task.

    An object appearing in several tasks must have the same image, class and box in each.
    """
    if not task_data:
        return pd.DataFrame(columns=OBJECT_COLUMNS)
    anns = [a for data in task_data.values() for a in data["annotations"]]
    tasks = np.repeat(list(task_data), [len(data["annotations"]) for data in task_data.values()])

    def column(key: str, dtype: type) -> np.ndarray:
        return np.fromiter((a[key] for a in anns), dtype, len(anns))

    long = pd.DataFrame({
        "image_id": column("image_id", np.int64), "ann_id": column("id", np.int64),
        "coco_category_id": column("COCO_category_id", np.int64), "area": column("area", np.float64),
        "iscrowd": column("iscrowd", np.int8),
    })
    label = column("category_id", np.int8)
    boxes = np.fromiter(chain.from_iterable(a["bbox"] for a in anns), np.float64, 4 * len(anns))
    long[["x", "y", "w", "h"]] = boxes.reshape(-1, 4)
    order = np.lexsort((long["ann_id"].to_numpy(), long["image_id"].to_numpy()))
    long = long.iloc[order]
    first = ~long.duplicated(["image_id", "ann_id"]).to_numpy()
    row = np.cumsum(first) - 1  # each long row's object, objects sorted by (image, ann)
    table = long[first][OBJECT_COLUMNS].reset_index(drop=True)
    task, label = tasks[order], label[order]
    for t in sorted(task_data):
        values = np.full(len(table), -1, dtype=np.int8)
        mine = task == t
        values[row[mine]] = label[mine]
        table[label_column(t)] = pd.arrays.IntegerArray(values, values < 0)  # <NA> off the task
    return table


def image_table(task_data: dict[int, dict]) -> pd.DataFrame:
    """One row per image: ``image_id, width, height, file_name`` and ``task_{t}`` membership (bool)."""
    rows: dict[int, dict] = {}
    member: dict[int, set[int]] = {}
    for task, data in task_data.items():
        for img in data["images"]:
            rows.setdefault(img["id"], {"image_id": img["id"], "width": img["width"], "height": img["height"],
                                        "file_name": img.get("file_name", "")})
            member.setdefault(img["id"], set()).add(task)
    frame = pd.DataFrame(list(rows.values()), columns=["image_id", "width", "height", "file_name"])
    for task in task_data:
        frame[label_column(task)] = [task in member[i] for i in frame["image_id"]]
    return frame.sort_values("image_id", ignore_index=True)
