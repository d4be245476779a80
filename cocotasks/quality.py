"""Per-annotator quality: agreement with the others, Dawid–Skene reliability, gold accuracy, and the flag rule."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from cocotasks.aggregation import DawidSkene, dawid_skene
from cocotasks.vote_table import VoteTable

QUALITY_COLUMNS = ["annotator", "jobs", "agreement", "ds_sensitivity", "ds_specificity", "gold_accuracy",
                   "seconds_per_job", "flagged"]
CHANCE_LIMIT = 1.2  # sensitivity + specificity at or below this: no better than chance (1.0), or worse
GOLD_LIMIT = 0.8
MIN_JOBS = 5
MIN_GOLD_JOBS = 3
FLAG_RULE = (f"flagged: Dawid–Skene sensitivity + specificity <= {CHANCE_LIMIT} (no better than chance, or worse) "
             f"after at least {MIN_JOBS} jobs, or gold accuracy below {GOLD_LIMIT} after at least "
             f"{MIN_GOLD_JOBS} gold jobs")


def leave_one_out_agreement(table: VoteTable) -> np.ndarray:
    """Per worker: share of their votes that match the majority of the other annotators (ties left out)."""
    decided, majority = table.others_majority()
    agree = np.bincount(table.annotator, weights=decided & (table.vote == majority), minlength=table.n_workers)
    counted = np.bincount(table.annotator, weights=decided, minlength=table.n_workers)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counted > 0, agree / counted, np.nan)


def jobs_per_worker(table: VoteTable) -> np.ndarray:
    """Per worker: how many (task, image) items they voted on."""
    pairs = np.unique(np.column_stack([table.annotator, table.task, table.image]), axis=0)
    return np.bincount(pairs[:, 0], minlength=table.n_workers) if len(pairs) else np.zeros(table.n_workers, int)


def gold_accuracy(gold_votes: VoteTable, answers: Mapping[tuple[int, int, int], int]) -> dict[str, tuple[float, int]]:
    """Per annotator of the gold votes: (share of object votes equal to the known answer, gold jobs)."""
    truth = np.array([answers.get(tuple(k), -1) for k in gold_votes.keys.tolist()], dtype=np.int8).reshape(-1)
    known = truth[gold_votes.item] >= 0
    right = np.bincount(gold_votes.annotator, weights=known & (gold_votes.vote == truth[gold_votes.item]),
                        minlength=gold_votes.n_workers)
    counted = np.bincount(gold_votes.annotator, weights=known, minlength=gold_votes.n_workers)
    jobs = jobs_per_worker(gold_votes)
    return {name: (float(right[w] / counted[w]), int(jobs[w]))
            for w, name in enumerate(gold_votes.names) if counted[w] > 0}


def gold_flagged(gold: tuple[float, int] | None) -> bool:
    """The gold half of :data:`FLAG_RULE`, for (gold accuracy, gold jobs)."""
    return gold is not None and gold[1] >= MIN_GOLD_JOBS and gold[0] < GOLD_LIMIT


def is_flagged(jobs: int, sensitivity: float, specificity: float, gold: tuple[float, int] | None) -> bool:
    """The rule of :data:`FLAG_RULE`."""
    return (jobs >= MIN_JOBS and sensitivity + specificity <= CHANCE_LIMIT) or gold_flagged(gold)


def quality_table(table: VoteTable, gold: Mapping[str, tuple[float, int]] | None = None,
                  seconds_per_job: Mapping[str, float] | None = None, jobs: Mapping[str, int] | None = None,
                  fit: DawidSkene | None = None) -> pd.DataFrame:
    """One row per annotator (columns :data:`QUALITY_COLUMNS`), flagged ones first, then by name.

    Dawid–Skene is fitted once over every item of ``table`` unless ``fit`` is given. ``gold`` comes from
    :func:`gold_accuracy`; annotators who only did gold jobs appear too, with empty vote columns.
    """
    gold, seconds_per_job = gold or {}, seconds_per_job or {}
    fit = fit if fit is not None else dawid_skene(table)
    agreement = leave_one_out_agreement(table)
    voted = jobs_per_worker(table)
    rows = []
    code = {name: w for w, name in enumerate(table.names)}
    for name in sorted(set(table.names) | set(gold) | set(jobs or {})):
        w = code.get(name)
        count = (jobs or {}).get(name, int(voted[w]) if w is not None else 0)
        sens = float(fit.sensitivity[w]) if w is not None else np.nan
        spec = float(fit.specificity[w]) if w is not None else np.nan
        rows.append({"annotator": name, "jobs": count, "agreement": agreement[w] if w is not None else np.nan,
                     "ds_sensitivity": sens, "ds_specificity": spec,
                     "gold_accuracy": gold[name][0] if name in gold else np.nan,
                     "seconds_per_job": seconds_per_job.get(name, np.nan),
                     "flagged": is_flagged(count, sens, spec, gold.get(name))})
    frame = pd.DataFrame(rows, columns=QUALITY_COLUMNS)
    return frame.sort_values(["flagged", "annotator"], ascending=[False, True], ignore_index=True)


def quality_csv(frame: pd.DataFrame) -> str:
    """The table as CSV: 3 decimals, empty cells for unknown values, ``true``/``false`` flags."""
    out = frame.copy()
    out["flagged"] = out["flagged"].map({True: "true", False: "false"})
    return out.to_csv(index=False, float_format="%.3f", na_rep="", lineterminator="\n")
