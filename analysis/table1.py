"""The paper's Table 1 per task and overall, computed from the object frame (and votes, when given)."""

from __future__ import annotations

import pandas as pd

from cocotasks.catalogue import load_catalogue

from .inputs import Dataset

TABLE1_COLUMNS = ["task", "name", "selected_categories", "objects_of_selected_categories", "objects_chosen",
                  "intra_class_differentiations", "annotation_consistency", "fleiss_kappa", "krippendorff_alpha"]
AGREEMENT_COLUMNS = TABLE1_COLUMNS[6:]
OVERALL = "overall"


def task_names(tasks: list[int]) -> dict[int, str]:
    """Short task names from the built-in catalogue; ``task N`` for numbers it does not know."""
    catalogue = load_catalogue()
    return {t: catalogue[t].name if t in catalogue.numbers else f"task {t}" for t in tasks}


def table1(dataset: Dataset, agreement: pd.DataFrame | None = None) -> pd.DataFrame:
    """Table 1: one row per task plus an ``overall`` row (sums; distinct classes; pooled agreement).

    Columns the input cannot support are <NA>: object counts beyond the preferred ones for the
    positives-only format, agreement without votes (or for a task nobody voted on).
    """
    objects = dataset.objects
    chosen = objects[objects["preferred"] == 1]
    index = pd.Index(dataset.tasks, name="task")
    columns = {
        "selected_categories": chosen.groupby("task")["coco_category_id"].nunique(),
        "objects_of_selected_categories": _selected_class_objects(objects, chosen) if dataset.complete else None,
        "objects_chosen": chosen.groupby("task").size(),
        "intra_class_differentiations": _intra_class(objects) if dataset.complete else None,
    }
    frame = pd.DataFrame({name: _per_task(values, index) for name, values in columns.items()})
    totals = frame.sum(skipna=False)
    totals["selected_categories"] = chosen["coco_category_id"].nunique()
    frame = pd.concat([frame, totals.to_frame(OVERALL).T]).astype("Int64")
    frame.index.name = "task"
    for column in AGREEMENT_COLUMNS:
        values = agreement[column] if agreement is not None else pd.Series(dtype="float64")
        frame[column] = values.reindex(frame.index).astype("Float64")
    names = task_names(dataset.tasks)
    frame.insert(0, "name", [names.get(t, "all tasks") for t in frame.index])
    return frame.reset_index()[TABLE1_COLUMNS]


def _per_task(values: pd.Series | None, index: pd.Index) -> pd.Series:
    """Counts per task, 0 for tasks absent from ``values``; all <NA> when not computable (None)."""
    if values is None:
        return pd.Series(pd.NA, index=index, dtype="Int64")
    return values.reindex(index, fill_value=0).astype("Int64")


def _selected_class_objects(objects: pd.DataFrame, chosen: pd.DataFrame) -> pd.Series:
    """Per task: all instances of the classes with at least one preferred instance."""
    selected = chosen[["task", "coco_category_id"]].drop_duplicates()
    return objects.merge(selected, on=["task", "coco_category_id"]).groupby("task").size()


def _intra_class(objects: pd.DataFrame) -> pd.Series:
    """Per task: instances in (image, class) groups where some but not all instances are preferred."""
    groups = objects.groupby(["task", "image_id", "coco_category_id"], sort=False)["preferred"].agg(["size", "sum"])
    mixed = groups[(groups["sum"] > 0) & (groups["sum"] < groups["size"])]
    return mixed.groupby("task")["size"].sum()
