"""Annotator agreement from raw votes: consistency, Fleiss' kappa, Krippendorff's alpha, per-annotator
agreement with the majority, and majority vote against Dawid–Skene."""

from __future__ import annotations

import warnings

import krippendorff
import numpy as np
import pandas as pd
from statsmodels.stats.inter_rater import fleiss_kappa
from tqdm import tqdm

from cocotasks.aggregation import dawid_skene
from cocotasks.vote_table import VoteTable, consistency

AGREEMENT_COLUMNS = ["voted_objects", "annotation_consistency", "fleiss_kappa", "fleiss_objects",
                     "fleiss_raters", "krippendorff_alpha"]


def object_frame(table: VoteTable) -> pd.DataFrame:
    """Per item of ``table`` (sorted): ``task, image_id, ann_id``, its tally ``n`` (votes) and ``k`` (yes) and
    the ``majority`` label, as the flips file and the notes show them."""
    yes, total = table.counts()
    return pd.DataFrame({"task": table.keys[:, 0], "image_id": table.keys[:, 1], "ann_id": table.keys[:, 2],
                         "n": total, "k": yes, "majority": table.majority()})


def fleiss(yes: np.ndarray, total: np.ndarray) -> tuple[float, int, int]:
    """Fleiss' kappa (statsmodels) over objects with complete votes, i.e. the most common vote count.

    Returns ``(kappa, objects used, raters per object)``; kappa is NaN when undefined (fewer than 2
    raters, or every vote the same).
    """
    if not len(total):
        return np.nan, 0, 0
    sizes = pd.Series(total).value_counts()
    raters = int(sizes[sizes == sizes.max()].index.max())
    full = total == raters
    if raters < 2:
        return np.nan, int(full.sum()), raters
    table = np.column_stack([total[full] - yes[full], yes[full]])
    with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        kappa = float(fleiss_kappa(table, method="fleiss"))
    return (kappa if np.isfinite(kappa) else np.nan), int(full.sum()), raters


def krippendorff_alpha(yes: np.ndarray, total: np.ndarray) -> float:
    """Nominal Krippendorff's alpha (the ``krippendorff`` package) from per-object vote counts.

    Objects with fewer than two votes do not pair and are ignored, as missing votes are in the
    annotator × object reliability matrix; NaN when undefined (a single value throughout).
    """
    if not len(total):
        return np.nan
    value_counts = np.column_stack([total - yes, yes]).astype(np.float64)
    try:
        with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            alpha = float(krippendorff.alpha(value_counts=value_counts, level_of_measurement="nominal"))
    except ValueError:  # one value in the whole domain, or no pairable unit
        return np.nan
    return alpha if np.isfinite(alpha) else np.nan


def agreement_by_task(table: VoteTable) -> pd.DataFrame:
    """Agreement per task and over all tasks pooled (index: task numbers, then ``"overall"``)."""
    yes, total = table.counts()
    rows = {task: _agreement_row(yes[items], total[items]) for task, items in table.task_items()}
    rows["overall"] = _agreement_row(yes, total)
    frame = pd.DataFrame.from_dict(rows, orient="index", columns=AGREEMENT_COLUMNS)
    frame.index.name = "task"
    return frame


def _agreement_row(yes: np.ndarray, total: np.ndarray) -> list:
    kappa, used, raters = fleiss(yes, total)
    return [int((total >= 2).sum()), consistency(yes, total), kappa, used, raters, krippendorff_alpha(yes, total)]


def annotator_agreement(table: VoteTable) -> pd.DataFrame:
    """Each annotator against the majority of the *other* annotators of the same objects.

    Objects where the others tie are left out. Columns: ``annotator, tasks, images, votes, yes_rate,
    agreement, kappa`` (Cohen's kappa of annotator vs. that majority); lowest agreement first, so
    careless annotators head the list.
    """
    decided, majority = table.others_majority()
    names = pd.Index(table.names, dtype=object)
    joined = pd.DataFrame({
        "annotator": pd.Categorical.from_codes(table.annotator[decided], categories=names),
        "task": table.task[decided], "image_id": table.image[decided], "vote": table.vote[decided],
        "majority": majority[decided], "agree": (table.vote[decided] == majority[decided]).astype("float64")})
    grouped = joined.groupby("annotator", sort=True, observed=True)
    out = grouped.agg(tasks=("task", "nunique"), images=("image_id", "nunique"), votes=("vote", "size"),
                      yes_rate=("vote", "mean"), majority_rate=("majority", "mean"), agreement=("agree", "mean"))
    p_a, p_m = out["yes_rate"], out["majority_rate"]
    expected = p_a * p_m + (1 - p_a) * (1 - p_m)
    with np.errstate(invalid="ignore", divide="ignore"):
        kappa = (out["agreement"] - expected) / (1 - expected)
    out["kappa"] = kappa.where(expected < 1)
    out = out.drop(columns="majority_rate").reset_index()
    return out.sort_values(["agreement", "votes"], ascending=[True, False], ignore_index=True)


def dawid_skene_flips(table: VoteTable, n_iter: int = 100, progress: bool = False) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Fit Dawid–Skene per task (:func:`cocotasks.aggregation.dawid_skene`) and compare it with the majority.

    Returns the per-task summary (``task, objects, majority_preferred, dawid_skene_preferred, flips,
    to_preferred, to_not_preferred`` plus an ``overall`` row) and the flipped objects
    (``task, image_id, ann_id, n, k, majority, dawid_skene``).
    """
    codes = object_frame(table)
    labels = np.zeros(len(codes), dtype=np.int8)
    tasks = list(table.by_task())
    for _task, items, part in tqdm(tasks, desc="Dawid–Skene", unit="task", disable=not progress, leave=False):
        labels[items] = dawid_skene(part, n_iter=n_iter).labels
    codes["dawid_skene"] = labels
    rows = {task: _flip_row(group) for task, group in codes.groupby("task", sort=True)}
    rows["overall"] = _flip_row(codes)
    summary = pd.DataFrame.from_dict(rows, orient="index")
    summary.index.name = "task"
    flipped = codes[codes["majority"] != codes["dawid_skene"]]
    return summary.reset_index(), flipped.reset_index(drop=True)


def _flip_row(group: pd.DataFrame) -> dict:
    majority, ds = group["majority"], group["dawid_skene"]
    return {
        "objects": len(group),
        "majority_preferred": int(majority.sum()),
        "dawid_skene_preferred": int(ds.sum()),
        "flips": int((majority != ds).sum()),
        "to_preferred": int(((majority == 0) & (ds == 1)).sum()),
        "to_not_preferred": int(((majority == 1) & (ds == 0)).sum()),
    }
