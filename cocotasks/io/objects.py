"""Per-split tables built once from the task files: one row per object, one label column per task."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from cocotasks.errors import input_error
from cocotasks.io.task_files import find_task_files, read_task_file

OBJECT_COLUMNS = ["image_id", "ann_id", "coco_category_id", "x", "y", "w", "h", "area", "iscrowd"]


def label_column(task: int) -> str:
    """Name of the label column of ``task`` in an object table."""
    return f"task_{task}"


def read_split(directory: str | Path, split: str, tasks: list[int] | None = None) -> dict[int, dict]:
    """Read the task files of one split, ``{task: coco_dict}``; missing files are an error."""
    found = find_task_files(directory, split)
    wanted = tasks if tasks is not None else sorted(t for t, _ in found)
    if not wanted:
        raise input_error(directory, None, f"no task_*_{split}.json files")
    missing = [t for t in wanted if (t, split) not in found]
    if missing:
        raise input_error(directory, None, f"missing task files for split {split}: tasks {missing}")
    return {t: read_task_file(found[(t, split)]) for t in wanted}


def object_table(task_data: dict[int, dict]) -> pd.DataFrame:
    """Join all tasks' objects: one row per (image, object), ``task_{t}`` = 1/0, or <NA> off the task.

    An object appearing in several tasks must have the same image, class and box in each.
    """
    frames = []
    for task, data in task_data.items():
        anns = data["annotations"]
        frame = pd.DataFrame({
            "image_id": np.fromiter((a["image_id"] for a in anns), np.int64, len(anns)),
            "ann_id": np.fromiter((a["id"] for a in anns), np.int64, len(anns)),
            "coco_category_id": np.fromiter((a["COCO_category_id"] for a in anns), np.int64, len(anns)),
            "area": np.fromiter((a["area"] for a in anns), np.float64, len(anns)),
            "iscrowd": np.fromiter((a["iscrowd"] for a in anns), np.int8, len(anns)),
            "label": np.fromiter((a["category_id"] for a in anns), np.int8, len(anns)),
            "task": task,
        })
        boxes = np.array([a["bbox"] for a in anns], dtype=np.float64).reshape(-1, 4)
        frame[["x", "y", "w", "h"]] = boxes
        frames.append(frame)
    if not frames:
        return pd.DataFrame(columns=OBJECT_COLUMNS)
    long = pd.concat(frames, ignore_index=True)
    objects = long.drop_duplicates(["image_id", "ann_id"])[OBJECT_COLUMNS]
    labels = long.pivot_table(index=["image_id", "ann_id"], columns="task", values="label", aggfunc="first")
    labels.columns = [label_column(t) for t in labels.columns]
    table = objects.set_index(["image_id", "ann_id"]).join(labels.astype("Int8")).reset_index()
    return table.sort_values(["image_id", "ann_id"], ignore_index=True)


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
