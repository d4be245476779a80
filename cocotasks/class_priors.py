"""Class priors: the fraction of each COCO class's instances preferred per task (pick-best-class ranking)."""

from __future__ import annotations

import pandas as pd

from cocotasks.categories import category_by_id

PRIOR_COLUMNS = ["task", "coco_category_id", "name", "instances", "preferred", "fraction"]


def class_priors(labels: pd.DataFrame) -> pd.DataFrame:
    """Per task and class present in the task's images: instances, preferred instances and their fraction.

    ``labels`` has one row per (task, object of an image in the task's list) with columns ``task``,
    ``coco_category_id`` and ``preferred`` (1/0). Rows are ranked per task by ``fraction`` (highest
    first), ties by more instances, then by class id.
    """
    if labels.empty:
        return pd.DataFrame(columns=PRIOR_COLUMNS)
    frame = (labels.astype({"preferred": "int64"}).groupby(["task", "coco_category_id"])["preferred"]
             .agg(instances="size", preferred="sum").reset_index())
    frame["fraction"] = frame["preferred"] / frame["instances"]
    names = category_by_id()
    frame["name"] = [names[c]["name"] if c in names else f"class {c}" for c in frame["coco_category_id"]]
    frame = frame.sort_values(["task", "fraction", "instances", "coco_category_id"],
                              ascending=[True, False, False, True], ignore_index=True)
    return frame[PRIOR_COLUMNS]
