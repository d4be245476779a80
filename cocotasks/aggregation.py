"""From many 0/1 votes per object to one label and a soft label: majority or Dawid–Skene over a :class:`VoteTable`.

Shared by the campaign export, the quality table, the statistics and the quality benchmark. An *item*
is one (task, image, object); a *worker* is one annotator. Dawid–Skene is a vectorised EM that follows
crowd-kit's ``DawidSkene`` step for step (majority-vote start, the same clipping and stopping rule) and
is checked against it in the tests; it runs on sparse matrices, so a campaign of millions of votes fits
in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse

from cocotasks.vote_table import VoteTable

EPS = 1e-10  # crowd-kit's floor for probabilities before taking logs
DEFAULT_ITERATIONS = 100
DEFAULT_TOLERANCE = 1e-5
AGGREGATIONS = ("majority", "dawid-skene")

SoftLabels = dict[int, dict[int, dict[int, float]]]  # {task: {image_id: {ann_id: p_preferred}}}


@dataclass(frozen=True)
class DawidSkene:
    """A fitted two-class Dawid–Skene model.

    ``posterior[i]``: P(item i is preferred); ``prior``: (P(not), P(preferred)); ``errors[w, l, c]``:
    P(worker w votes l | true class c), as crowd-kit's ``errors_``.
    """

    posterior: np.ndarray
    prior: np.ndarray
    errors: np.ndarray
    iterations: int

    @property
    def labels(self) -> np.ndarray:
        """Most probable class per item (ties: not preferred, as crowd-kit's ``idxmax``)."""
        return (self.posterior > 1 - self.posterior).astype(np.int8)

    @property
    def sensitivity(self) -> np.ndarray:
        """Per worker: P(votes preferred | preferred)."""
        return self.errors[:, 1, 1]

    @property
    def specificity(self) -> np.ndarray:
        """Per worker: P(votes not preferred | not preferred)."""
        return self.errors[:, 0, 0]


def dawid_skene(table: VoteTable, n_iter: int = DEFAULT_ITERATIONS, tol: float = DEFAULT_TOLERANCE) -> DawidSkene:
    """Fit Dawid–Skene by EM on every vote of ``table`` at once (crowd-kit's algorithm, vectorised)."""
    if not table.n_items:
        return DawidSkene(np.zeros(0), np.full(2, 0.5), np.full((table.n_workers, 2, 2), 0.5), 0)
    columns = 2 * table.annotator + table.vote  # one column per (worker, vote)
    onehot = sparse.csr_matrix((np.ones(len(columns)), (table.item, columns)),
                               shape=(table.n_items, 2 * table.n_workers))
    onehot_t = onehot.T.tocsr()
    n_votes = max(len(columns), 1)
    per_item = np.asarray(onehot.sum(axis=1)).reshape(-1)
    share = np.asarray(onehot[:, 1::2].sum(axis=1)).reshape(-1) / np.maximum(per_item, 1)
    probas = np.column_stack([1 - share, share])  # the majority-vote start
    prior = probas.mean(axis=0)
    errors = _m_step(onehot_t, probas, table.n_workers)
    loss, iterations = -np.inf, 0
    for iterations in range(1, n_iter + 1):  # noqa: B007 - the count is the fit's result
        probas = _e_step(onehot, prior, errors)
        prior = probas.mean(axis=0)
        errors = _m_step(onehot_t, probas, table.n_workers)
        new_loss = _evidence_lower_bound(onehot, per_item, probas, prior, errors) / n_votes
        if new_loss - loss < tol:
            break
        loss = new_loss
    return DawidSkene(np.clip(probas[:, 1], EPS, None), prior, errors, iterations)


def _m_step(onehot_t: sparse.csr_matrix, probas: np.ndarray, n_workers: int) -> np.ndarray:
    counts = np.clip((onehot_t @ probas).reshape(n_workers, 2, 2), EPS, None)
    return counts / counts.sum(axis=1, keepdims=True)


def _e_step(onehot: sparse.csr_matrix, prior: np.ndarray, errors: np.ndarray) -> np.ndarray:
    log_likelihood = np.log2(np.clip(prior, EPS, None)) + onehot @ np.log2(errors.reshape(-1, 2))
    gap = np.clip(log_likelihood[:, 0] - log_likelihood[:, 1], -1000.0, 1000.0)
    # two classes: crowd-kit's shifted and normalised exp2, written as logistic functions of the gap
    return np.column_stack([1.0 / (1.0 + np.exp2(-gap)), 1.0 / (1.0 + np.exp2(gap))])


def _evidence_lower_bound(onehot: sparse.csr_matrix, per_item: np.ndarray, probas: np.ndarray, prior: np.ndarray,
                          errors: np.ndarray) -> float:
    expected = onehot @ np.log(errors.reshape(-1, 2)) + per_item[:, None] * np.log(np.clip(prior, EPS, None))
    clipped = np.clip(probas, EPS, None)
    return float((probas * expected).sum() - (np.log(clipped) * clipped).sum())


def aggregate(table: VoteTable, method: str, min_votes: int | None = None,
              k: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per item: (label, p_preferred) by ``majority`` (see :meth:`VoteTable.majority`; p = the vote share)
    or ``dawid-skene`` (fitted once over every item; p = the posterior)."""
    if method == "majority":
        return table.majority(min_votes, k), table.vote_share()
    if method == "dawid-skene":
        fit = dawid_skene(table)
        return fit.labels, fit.posterior
    raise ValueError(f"unknown aggregation {method!r}; expected one of {', '.join(AGGREGATIONS)}")
