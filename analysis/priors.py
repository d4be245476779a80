"""Class priors: the fraction of each COCO class's instances preferred per task (pick-best-class ranking)."""

from __future__ import annotations

import pandas as pd

from cocotasks.categories import category_by_id
from cocotasks.io.objects import label_column

PRIOR_COLUMNS = ["task", "coco_category_id", "name", "instances", "preferred", "fraction"]


def class_priors(object_table: pd.DataFrame, tasks: list[int]) -> pd.DataFrame:
    """Per task and class present in the task's images: instances, preferred instances and their fraction.

    ``object_table`` is the core wide table (:func:`cocotasks.io.objects.object_table`, one
    ``task_{t}`` column of 1/0/<NA> per task). Rows are ranked per task by ``fraction`` (highest
    first), ties by more instances, then by class id.
    """
    parts = []
    for task in tasks:
        column = label_column(task)
        if column not in object_table.columns:
            continue
        labels = object_table[column]
        known = labels.notna()
        present = object_table.loc[known, ["coco_category_id"]].assign(preferred=labels[known].astype("int64"))
        grouped = present.groupby("coco_category_id")["preferred"].agg(instances="size", preferred="sum")
        parts.append(grouped.reset_index().assign(task=task))
    if not parts:
        return pd.DataFrame(columns=PRIOR_COLUMNS)
    frame = pd.concat(parts, ignore_index=True)
    frame["fraction"] = frame["preferred"] / frame["instances"]
    names = category_by_id()
    frame["name"] = [names[c]["name"] if c in names else f"class {c}" for c in frame["coco_category_id"]]
    frame = frame.sort_values(["task", "fraction", "instances", "coco_category_id"],
                              ascending=[True, False, False, True], ignore_index=True)
    return frame[PRIOR_COLUMNS]
