"""Vote arithmetic shared by the demo panel, the campaign export and the statistics.

Votes of one task are ``{image_id: {annotator: {ann_id: 0|1}}}`` (one task of the raw-votes file).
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


def tally(task_votes: TaskVotes) -> dict[int, tuple[int, int]]:
    """Per object: (yes votes, all votes)."""
    counts: dict[int, list[int]] = {}
    for ballots in task_votes.values():
        for ballot in ballots.values():
            for ann, vote in ballot.items():
                entry = counts.setdefault(ann, [0, 0])
                entry[0] += int(vote)
                entry[1] += 1
    return {ann: (yes, total) for ann, (yes, total) in counts.items()}


def majority_labels(task_votes: TaskVotes, min_votes: int | None = None) -> dict[int, int]:
    """Label per object: 1 when at least ``min_votes`` annotators chose it (default: more than half)."""
    if min_votes is None:
        return {ann: int(2 * yes > total) for ann, (yes, total) in tally(task_votes).items()}
    return {ann: int(yes >= min_votes) for ann, (yes, _) in tally(task_votes).items()}


def task_agreement(task_votes: TaskVotes) -> float | None:
    """Annotation consistency of one task: :func:`pair_agreement` averaged over objects with ≥ 2 votes."""
    counts = np.array(list(tally(task_votes).values()), dtype=np.int64).reshape(-1, 2)
    values = pair_agreement(counts[:, 1], counts[:, 0])
    values = values[~np.isnan(values)]
    return float(values.mean()) if len(values) else None
