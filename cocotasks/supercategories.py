"""Derive each task's useful COCO supercategories from the objects annotators chose.

Rule: a supercategory is useful for a task when its classes make up at least ``threshold`` of the
task's preferred objects (default 3 %); supercategories are listed by decreasing share.
"""

from __future__ import annotations

from dataclasses import replace

import pandas as pd

from cocotasks.catalogue import Catalogue
from cocotasks.categories import supercategory_of

DEFAULT_SHARE_THRESHOLD = 0.03


def supercategory_shares(preferred: pd.DataFrame) -> pd.DataFrame:
    """Share of each task's preferred objects per supercategory: ``task, supercategory, objects, share``."""
    frame = preferred.assign(supercategory=preferred["coco_category_id"].map(supercategory_of))
    counts = frame.groupby(["task", "supercategory"]).size().rename("objects").reset_index()
    counts["share"] = counts["objects"] / counts.groupby("task")["objects"].transform("sum")
    return counts.sort_values(["task", "share", "supercategory"], ascending=[True, False, True], ignore_index=True)


def derive_catalogue(base: Catalogue, preferred: pd.DataFrame,
                     threshold: float = DEFAULT_SHARE_THRESHOLD) -> Catalogue:
    """``base`` with each task's supercategories replaced by those reaching ``threshold``.

    A task with no preferred object keeps its supercategories from ``base``.
    """
    shares = supercategory_shares(preferred)
    useful = shares[shares["share"] >= threshold].groupby("task")["supercategory"].apply(tuple)
    tasks = tuple(replace(t, supercategories=useful.get(t.number, t.supercategories)) for t in base.tasks)
    return Catalogue(tasks, source="derived", share_threshold=threshold)
