"""Qualification before live work: a new annotator's first N jobs are gold, and a score below P holds them out.

The score is :func:`~cocotasks.quality.gold_accuracy` over the annotator's first N gold jobs (in the vote
table's order, the order of submission). Until they have done N, an annotator is *pending*; then
*qualified* or *not qualified*; the admin can let anyone in (*admitted*). Only the votes of qualified and
admitted annotators count: in a table built offline (the trial) :func:`hold_out` marks the others suspended, so
every consumer of the vote table leaves their votes out; the server holds them out by the same suspended flag,
stored per user (``users.suspended``).
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from cocotasks.quality import gold_accuracy
from cocotasks.vote_table import VoteTable

PENDING, QUALIFIED, NOT_QUALIFIED, ADMITTED = "pending", "qualified", "not qualified", "admitted"
COUNTING = frozenset({QUALIFIED, ADMITTED})


@dataclass(frozen=True)
class QualificationRule:
    """N (``jobs``, the gold jobs that open a new annotator's work) and P (``pass_score``)."""

    jobs: int
    pass_score: float

    def __post_init__(self) -> None:
        if self.jobs < 1 or not 0 <= self.pass_score <= 1:
            raise ValueError(f"need N >= 1 and 0 <= P <= 1, got N = {self.jobs}, P = {self.pass_score}")


def next_job_is_gold(gold_jobs_done: int, rule: QualificationRule) -> bool:
    """Whether an annotator's next job must be gold: they have done fewer than N gold jobs."""
    return gold_jobs_done < rule.jobs


def first_gold_jobs(table: VoteTable, n: int) -> VoteTable:
    """The gold votes of each annotator's first ``n`` gold jobs (a job: one (task, image)), in table order."""
    gold = table.select(table.gold)
    votes = pd.DataFrame({"annotator": gold.annotator, "task": gold.task, "image": gold.image})
    jobs = votes.drop_duplicates()  # each job at its first vote, in table order
    jobs = jobs.assign(rank=jobs.groupby("annotator").cumcount())
    rank = votes.merge(jobs, on=["annotator", "task", "image"], how="left")["rank"].to_numpy()
    return gold.select(rank < n)

def qualification(table: VoteTable, answers: Mapping[tuple[int, int, int], int], rule: QualificationRule,
                  admitted: Collection[str] = ()) -> pd.DataFrame:
    """One row per annotator of ``table`` (sorted by name): ``annotator, gold_jobs, score, status``.

    ``answers``: the gold objects' known labels ``{(task, image_id, ann_id): 0|1}``; ``gold_jobs`` and
    ``score`` are over the first N gold jobs (score NaN without any); ``admitted``: whom the admin let in.
    """
    scored = gold_accuracy(first_gold_jobs(table, rule.jobs), answers) if table.gold.any() else {}
    rows = []
    for name in sorted(table.names):
        score, jobs = scored.get(name, (np.nan, 0))
        status = (ADMITTED if name in admitted else PENDING if jobs < rule.jobs
                  else QUALIFIED if score >= rule.pass_score else NOT_QUALIFIED)
        rows.append({"annotator": name, "gold_jobs": jobs, "score": score, "status": status})
    return pd.DataFrame(rows, columns=["annotator", "gold_jobs", "score", "status"])


def hold_out(table: VoteTable, status: Mapping[str, str]) -> VoteTable:
    """``table`` with every annotator whose ``status`` does not count (pending, not qualified) suspended."""
    out = np.array([status.get(name, PENDING) not in COUNTING for name in table.names], dtype=bool)
    return replace(table, suspended=table.suspended | out)
