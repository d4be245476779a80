"""Annotator agreement from raw votes: consistency, Fleiss' kappa, Krippendorff's alpha, per-annotator
agreement with the majority, and majority vote against Dawid–Skene."""

from __future__ import annotations

import warnings

import krippendorff
import numpy as np
import pandas as pd
from statsmodels.stats.inter_rater import fleiss_kappa
from tqdm import tqdm

from cocotasks.aggregation import VoteTable, dawid_skene
from cocotasks.quality import others_majority
from cocotasks.vote_tally import majority, pair_agreement

OBJECT_KEYS = ["task", "image_id", "ann_id"]
AGREEMENT_COLUMNS = ["voted_objects", "annotation_consistency", "fleiss_kappa", "fleiss_objects",
                     "fleiss_raters", "krippendorff_alpha"]


def object_votes(votes: pd.DataFrame) -> pd.DataFrame:
    """Per (task, image, object): ``n`` votes, ``k`` of them yes, and the ``majority`` label (2k > n)."""
    counts = votes.groupby(OBJECT_KEYS, sort=True)["vote"].agg(n="size", k="sum").reset_index()
    counts["n"] = counts["n"].astype("int64")
    counts["k"] = counts["k"].astype("int64")
    counts["majority"] = majority(counts["k"].to_numpy(), counts["n"].to_numpy())
    return counts


def consistency(counts: pd.DataFrame) -> float:
    """Annotation consistency: :func:`pair_agreement` averaged over objects with at least 2 votes."""
    two = counts[counts["n"] >= 2]
    return float(pair_agreement(two["n"], two["k"]).mean()) if len(two) else np.nan


def fleiss(counts: pd.DataFrame) -> tuple[float, int, int]:
    """Fleiss' kappa (statsmodels) over objects with complete votes, i.e. the most common vote count.

    Returns ``(kappa, objects used, raters per object)``; kappa is NaN when undefined (fewer than 2
    raters, or every vote the same).
    """
    if counts.empty:
        return np.nan, 0, 0
    sizes = counts["n"].value_counts()
    raters = int(sizes[sizes == sizes.max()].index.max())
    full = counts[counts["n"] == raters]
    if raters < 2:
        return np.nan, len(full), raters
    table = np.column_stack([full["n"] - full["k"], full["k"]])
    with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        kappa = float(fleiss_kappa(table, method="fleiss"))
    return (kappa if np.isfinite(kappa) else np.nan), len(full), raters


def krippendorff_alpha(counts: pd.DataFrame) -> float:
    """Nominal Krippendorff's alpha (the ``krippendorff`` package) from per-object vote counts.

    Objects with fewer than two votes do not pair and are ignored, as missing votes are in the
    annotator × object reliability matrix; NaN when undefined (a single value throughout).
    """
    if counts.empty:
        return np.nan
    value_counts = np.column_stack([counts["n"] - counts["k"], counts["k"]]).astype(np.float64)
    try:
        with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            alpha = float(krippendorff.alpha(value_counts=value_counts, level_of_measurement="nominal"))
    except ValueError:  # one value in the whole domain, or no pairable unit
        return np.nan
    return alpha if np.isfinite(alpha) else np.nan


def agreement_by_task(counts: pd.DataFrame) -> pd.DataFrame:
    """Agreement per task and over all tasks pooled (index: task numbers, then ``"overall"``)."""
    rows = {task: _agreement_row(group) for task, group in counts.groupby("task", sort=True)}
    rows["overall"] = _agreement_row(counts)
    frame = pd.DataFrame.from_dict(rows, orient="index", columns=AGREEMENT_COLUMNS)
    frame.index.name = "task"
    return frame


def _agreement_row(counts: pd.DataFrame) -> list:
    kappa, used, raters = fleiss(counts)
    return [int((counts["n"] >= 2).sum()), consistency(counts), kappa, used, raters, krippendorff_alpha(counts)]


def annotator_agreement(votes: pd.DataFrame, counts: pd.DataFrame) -> pd.DataFrame:
    """Each annotator against the majority of the *other* annotators of the same objects.

    Objects where the others tie are left out. Columns: ``annotator, tasks, images, votes, yes_rate,
    agreement, kappa`` (Cohen's kappa of annotator vs. that majority); lowest agreement first, so
    careless annotators head the list.
    """
    joined = votes.merge(counts[OBJECT_KEYS + ["n", "k"]], on=OBJECT_KEYS, how="left")
    decided, majority = others_majority(joined["k"].to_numpy(), joined["n"].to_numpy(), joined["vote"].to_numpy())
    joined = joined[decided].assign(majority=majority[decided])
    joined["agree"] = (joined["vote"] == joined["majority"]).astype("float64")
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


def dawid_skene_flips(votes: pd.DataFrame, counts: pd.DataFrame, n_iter: int = 100,
                      progress: bool = False) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Fit Dawid–Skene per task (:func:`cocotasks.aggregation.dawid_skene`) and compare it with the majority.

    Returns the per-task summary (``task, objects, majority_preferred, dawid_skene_preferred, flips,
    to_preferred, to_not_preferred`` plus an ``overall`` row) and the flipped objects
    (``task, image_id, ann_id, n, k, majority, dawid_skene``).
    """
    codes = counts.reset_index(drop=True)  # sorted by (task, image, object), as the vote table's items
    labels = np.zeros(len(codes), dtype=np.int8)
    tasks = list(VoteTable.from_frame(votes).by_task())
    for _task, items, table in tqdm(tasks, desc="Dawid–Skene", unit="task", disable=not progress, leave=False):
        labels[items] = dawid_skene(table, n_iter=n_iter).labels
    codes["dawid_skene"] = labels
    rows = {task: _flip_row(group) for task, group in codes.groupby("task", sort=True)}
    rows["overall"] = _flip_row(codes)
    summary = pd.DataFrame.from_dict(rows, orient="index")
    summary.index.name = "task"
    flipped = codes[codes["majority"] != codes["dawid_skene"]]
    return summary.reset_index(), flipped[OBJECT_KEYS + ["n", "k", "majority", "dawid_skene"]].reset_index(drop=True)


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
