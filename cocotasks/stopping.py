"""Stop when confident: the campaign's annotator model, the per-item rule, its refit schedule and which item next.

A campaign *item* is one (task, image); its objects are the vote table's items (rows of ``VoteTable.keys``).
Under the annotator model (Dawid–Skene fitted over every counted vote of the campaign) an object's
log-odds of being preferred is the prior's log-odds plus, for each of its counted votes, log P(vote |
preferred) − log P(vote | not preferred) of the voter; its *confidence* is the posterior of its most likely
label, max(p, 1 − p). An item with at least K annotators is *settled* when every object's confidence is at
least C; otherwise it stays *open* for one more annotator, up to M (*at the cap*). The state is a function
of the votes and the model, not of history, so a refit may reopen a settled item below M.

Before the first fit the rule uses :data:`PRIOR_MODEL` (every annotator right 9 times in 10, either label
equally likely). Between refits it uses the last model; an annotator the model has not seen votes with its pooled
confusion matrix (every fitted annotator's, weighted by votes). :func:`refit_due` says when R more counted
votes have arrived; a fit is one :func:`~cocotasks.aggregation.dawid_skene` over the campaign (a quarter of a
second at 250,000 votes, ``benchmarks/bench_quality.py --refit``), so a server can run it off the request path
and swap the model in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.special import expit

from cocotasks.aggregation import DawidSkene, dawid_skene
from cocotasks.vote_table import VoteTable

OPEN, SETTLED, CAPPED = 0, 1, 2
STATES = ("open", "settled", "at the cap")  # indexed by the codes above
POLICIES = ("completion-first", "least-confident-first")
DEFAULT_POLICY = "completion-first"  # why: docs/quality.md, "Which item next"


@dataclass(frozen=True)
class StopRule:
    """K, M and C of the rule: at least ``min_annotators``, at most ``max_annotators``, settled at ``confidence``."""

    min_annotators: int
    max_annotators: int
    confidence: float

    def __post_init__(self) -> None:
        if not 1 <= self.min_annotators <= self.max_annotators:
            raise ValueError(f"need 1 <= K <= M, got K = {self.min_annotators}, M = {self.max_annotators}")
        if not 0.5 < self.confidence <= 1:
            raise ValueError(f"the stop confidence must be in (0.5, 1], got {self.confidence}")


@dataclass(frozen=True)
class AnnotatorModel:
    """A fitted annotator model: ``errors[w, l, c]`` = P(annotator ``names[w]`` votes l | true class c).

    ``prior``: (P(not preferred), P(preferred)); ``pooled``: the (2, 2) confusion matrix of an annotator
    the fit has not seen; ``votes``: how many counted votes it was fitted on.
    """

    names: tuple[str, ...]
    errors: np.ndarray
    prior: np.ndarray
    pooled: np.ndarray
    votes: int

    @classmethod
    def from_fit(cls, table: VoteTable, fit: DawidSkene) -> AnnotatorModel:
        """The model of ``fit``, a Dawid–Skene fit of ``table``."""
        weight = np.bincount(table.annotator, minlength=table.n_workers).astype(np.float64)
        pooled = (np.tensordot(weight, fit.errors, axes=1) / weight.sum() if weight.sum()
                  else np.full((2, 2), 0.5))
        voted = weight > 0  # an annotator without counted votes is not fitted: the pooled matrix stands for them
        return cls(tuple(n for n, v in zip(table.names, voted, strict=True) if v), fit.errors[voted], fit.prior,
                   pooled, table.n_votes)

    @property
    def prior_log_odds(self) -> float:
        """log P(preferred) − log P(not preferred)."""
        return float(np.log(self.prior[1]) - np.log(self.prior[0]))

    def vote_weights(self, names: tuple[str, ...]) -> np.ndarray:
        """Per annotator of ``names`` and vote value v: log P(v | preferred) − log P(v | not preferred)."""
        errors = self.errors_of(names)
        return np.log(errors[:, :, 1]) - np.log(errors[:, :, 0])

    def errors_of(self, names: tuple[str, ...]) -> np.ndarray:
        """The (len(names), 2, 2) confusion matrices of ``names``: the pooled one for an annotator not fitted."""
        row = {name: w for w, name in enumerate(self.names)}
        return np.array([self.errors[row[n]] if n in row else self.pooled for n in names]).reshape(-1, 2, 2)


def confusion(sensitivity: float, specificity: float) -> np.ndarray:
    """An annotator's (2, 2) matrix ``[l, c]`` = P(vote l | class c) of its sensitivity and specificity."""
    return np.array([[specificity, 1 - sensitivity], [1 - specificity, sensitivity]])


PRIOR_ACCURACY = 0.9  # of an annotator, before the first fit: K = 3 unanimous votes settle at C 0.99, 2-1 does not
PRIOR_MODEL = AnnotatorModel((), np.zeros((0, 2, 2)), np.full(2, 0.5), confusion(PRIOR_ACCURACY, PRIOR_ACCURACY), 0)


def fit_model(table: VoteTable) -> AnnotatorModel:
    """Dawid–Skene over the votes of ``table`` that count (neither gold nor by suspended annotators), from the
    majority-vote start every time: a refit started from the last model stays in its basin, and the first models,
    fitted on few votes, can be poor ones."""
    counted = table.counted()
    return AnnotatorModel.from_fit(counted, dawid_skene(counted))


def refit_due(model: AnnotatorModel | None, counted_votes: int, every: int, growth: float = 0.0) -> bool:
    """Whether to refit: no model yet, or ``every`` counted votes more than the model has seen (and, with
    ``growth``, that many times its votes: refits every 10 % more votes keep a long campaign's cost linear)."""
    return model is None or counted_votes - model.votes >= max(every, growth * model.votes)


def object_log_odds(table: VoteTable, model: AnnotatorModel) -> np.ndarray:
    """Per object (item of ``table``, all of its votes counting): the log-odds of its being preferred."""
    weights = model.vote_weights(table.names)
    evidence = np.bincount(table.item, weights=weights[table.annotator, table.vote], minlength=table.n_items)
    return model.prior_log_odds + evidence


def posterior(table: VoteTable, model: AnnotatorModel) -> tuple[np.ndarray, np.ndarray]:
    """Per object of ``table``: (its most likely label, P(preferred)) under ``model`` (ties: not preferred)."""
    p = expit(object_log_odds(table, model))
    return (p > 0.5).astype(np.int8), p


def confidence(log_odds: np.ndarray | float) -> np.ndarray:
    """The posterior of the most likely label, max(p, 1 − p), of log-odds."""
    return expit(np.abs(log_odds))


def decide(annotators: np.ndarray, least_confidence: np.ndarray, rule: StopRule) -> np.ndarray:
    """Per item: :data:`OPEN`, :data:`SETTLED` or :data:`CAPPED`, from its annotators and least confident object."""
    annotators = np.asarray(annotators)
    settled = (annotators >= rule.min_annotators) & (np.asarray(least_confidence) >= rule.confidence)
    return np.where(settled, SETTLED, np.where(annotators >= rule.max_annotators, CAPPED, OPEN))


def item_states(table: VoteTable, model: AnnotatorModel, rule: StopRule,
                log_odds: np.ndarray | None = None) -> pd.DataFrame:
    """One row per (task, image) with counted votes, sorted: ``task, image, annotators, confidence, state``.

    ``annotators`` counts who voted on it, ``confidence`` is its least confident object's and ``state`` one of
    :data:`STATES` (a categorical: ``.cat.codes`` are :data:`OPEN`, :data:`SETTLED`, :data:`CAPPED`). Only the
    votes that count take part (see :func:`fit_model`); an item without any is not listed. ``log_odds``: the
    :func:`object_log_odds` of those votes when the caller has them already.
    """
    counted = table.counted()
    if log_odds is None:
        log_odds = object_log_odds(counted, model)
    elif len(log_odds) != counted.n_items:
        raise ValueError(f"log_odds: {len(log_odds)} values for {counted.n_items} objects with counted votes")
    keys = counted.keys
    starts = np.zeros(len(keys), dtype=bool)
    starts[:1] = True
    starts[1:] = (np.diff(keys[:, :2], axis=0) != 0).any(axis=1)
    first = np.flatnonzero(starts)
    least = np.minimum.reduceat(confidence(log_odds), first) if len(first) else np.zeros(0)
    pair = np.cumsum(starts) - 1  # each object's (task, image) row
    workers = max(counted.n_workers, 1)
    voters = np.unique(pair[counted.item] * workers + counted.annotator)
    annotators = np.bincount(voters // workers, minlength=len(first))
    states = pd.Categorical.from_codes(decide(annotators, least, rule), STATES)
    return pd.DataFrame({"task": keys[first, 0], "image": keys[first, 1], "annotators": annotators,
                         "confidence": least, "state": states})


def pick_next(candidates: np.ndarray, annotators: np.ndarray, least_confidence: np.ndarray,
              policy: str = DEFAULT_POLICY) -> int:
    """Which open item to serve next, as an index; −1 when no candidate is left.

    ``candidates``: the items the asking annotator may take (open, not theirs yet); ``completion-first``
    takes the one with the most annotators, ``least-confident-first`` the least confident; ties go to the
    first in queue order.
    """
    if not np.any(candidates):
        return -1
    if policy == "completion-first":
        return int(np.where(candidates, annotators, -1).argmax())
    if policy == "least-confident-first":
        return int(np.where(candidates, least_confidence, np.inf).argmin())
    raise ValueError(f"unknown policy {policy!r}; expected one of {', '.join(POLICIES)}")
