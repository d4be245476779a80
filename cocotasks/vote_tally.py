"""Vote arithmetic shared by the demo panel, the campaign export and the statistics.

Votes of one task are ``{image_id: {annotator: {ann_id: 0|1}}}`` (one task of the raw-votes file).
:func:`majority` is the one majority rule: the vote table, the statistics and the quality table call it.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

TaskVotes = Mapping[int, Mapping[str, Mapping[int, int]]]


def pair_agreement(n: np.ndarray | int, k: np.ndarray | int) -> np.ndarray:
    """Probability that two distinct annotators of an object agree, (k(k−1)+(n−k)(n−k−1))/(n(n−1)).

    ``n`` votes of which ``k`` say yes; NaN where ``n`` < 2. Works on arrays and on scalars.
    """
    n = np.asarray(n, dtype=np.float64)
    k = np.asarray(k, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n >= 2, (k * (k - 1) + (n - k) * (n - k - 1)) / (n * (n - 1)), np.nan)


def majority(yes: np.ndarray, total: np.ndarray, min_votes: int | None = None, k: int | None = None) -> np.ndarray:
    """The majority rule per object, 0/1 (int8): ``yes`` of ``total`` votes reach ``min_votes`` (default:
    more than half; a tie is not a majority).

    With ``k`` (the planned annotators per item), an object voted on by n > k annotators needs one
    more vote for every two beyond k (rounded up): ≥3 of 5 stays a strict majority of 6, 7, 8 or 9.
    """
    if min_votes is None:
        return (2 * yes > total).astype(np.int8)
    needed = min_votes + (0 if k is None else (np.maximum(total - k, 0) + 1) // 2)
    return (yes >= needed).astype(np.int8)


def tally_arrays(task_votes: TaskVotes) -> tuple[list[int], np.ndarray, np.ndarray]:
    """Per object, in the order first voted on: (object ids, yes votes, all votes)."""
    ids: list[int] = []
    votes: list[int] = []
    for ballots in task_votes.values():
        for ballot in ballots.values():
            ids += ballot.keys()
            votes += ballot.values()
    unique, first, inverse = np.unique(np.array(ids, dtype=np.int64), return_index=True, return_inverse=True)
    order = np.argsort(first)
    yes = np.bincount(inverse, weights=votes, minlength=len(unique)).astype(np.int64)
    return unique[order].tolist(), yes[order], np.bincount(inverse, minlength=len(unique))[order]


def tally(task_votes: TaskVotes) -> dict[int, tuple[int, int]]:
    """Per object: (yes votes, all votes)."""
    ids, yes, total = tally_arrays(task_votes)
    return dict(zip(ids, zip(yes.tolist(), total.tolist(), strict=True), strict=True))


def majority_labels(task_votes: TaskVotes, min_votes: int | None = None) -> dict[int, int]:
    """Label per object by :func:`majority`: 1 when at least ``min_votes`` annotators chose it (default: more
    than half)."""
    ids, yes, total = tally_arrays(task_votes)
    return dict(zip(ids, majority(yes, total, min_votes).tolist(), strict=True))


def task_agreement(task_votes: TaskVotes) -> float | None:
    """Annotation consistency of one task: :func:`pair_agreement` averaged over objects with ≥ 2 votes."""
    _, yes, total = tally_arrays(task_votes)
    values = pair_agreement(total, yes)
    values = values[~np.isnan(values)]
    return float(values.mean()) if len(values) else None
