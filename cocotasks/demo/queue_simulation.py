"""A campaign queue, simulated vote by vote: the stop-when-confident rule, its refits and which item next.

Every crowd member's vote on every object is known beforehand (the trial's votes); the queue serves one
open item at a time to the next annotator of its serving order, as a server would after each submission:
the item's state follows from the model of the last refit (:mod:`cocotasks.stopping`), the model is
refitted every R counted votes, and a refit recomputes every item's state (it may reopen one). Annotators
held out (not qualified) get no live work. The export at the end is Dawid–Skene over every live vote.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass

import numpy as np

from cocotasks.aggregation import dawid_skene
from cocotasks.stopping import (
    DEFAULT_POLICY,
    OPEN,
    STATES,
    AnnotatorModel,
    StopRule,
    confidence,
    decide,
    fit_model,
    item_states,
    object_log_odds,
    pick_next,
    refit_due,
)
from cocotasks.vote_table import VoteTable


@dataclass(frozen=True)
class Campaign:
    """Items as arrays: item i's objects are rows ``start[i]:start[i + 1]`` of ``votes`` (objects × annotators,
    every annotator's 0/1 vote) and ``truth``; ``order[i]`` its annotators' codes in serving order."""

    names: tuple[str, ...]
    start: np.ndarray
    votes: np.ndarray
    truth: np.ndarray
    order: np.ndarray

    @classmethod
    def from_ballots(cls, names: Sequence[str], ballots: Sequence[dict[str, dict[int, int]]],
                     truths: Sequence[dict[int, int]], orders: Sequence[Sequence[str]]) -> Campaign:
        """From per item: every annotator's ballot ``{name: {ann_id: vote}}``, the truth and the serving order."""
        code = {name: w for w, name in enumerate(names)}
        objects = [sorted(truth) for truth in truths]
        votes = np.array([[ballot[n][a] for n in names] for ballot, anns in zip(ballots, objects, strict=True)
                          for a in anns], dtype=np.int8).reshape(-1, len(names))
        truth = np.array([t[a] for t, anns in zip(truths, objects, strict=True) for a in anns], dtype=np.int8)
        order = np.array([[code[n] for n in o] for o in orders], dtype=np.int64).reshape(len(orders), len(names))
        return cls(tuple(names), np.cumsum([0, *map(len, objects)]), votes, truth, order)

    @property
    def n_items(self) -> int:
        """Number of (task, image) items."""
        return len(self.order)


@dataclass(frozen=True)
class QueueResult:
    """What a simulated campaign spent and got: accuracy of the export, live votes (ballots) per item, each
    item's annotators, the number of items started and still open after each ballot, and the final states."""

    accuracy: float
    votes_per_item: float
    annotators: np.ndarray
    half_done: np.ndarray
    states: dict[str, int]


def _vote_table(campaign: Campaign, log: np.ndarray) -> VoteTable:
    """The live votes so far (``log`` rows: object, annotator, vote) with each item as one image of task 0."""
    objects = log[:, 0]
    item = np.searchsorted(campaign.start, objects, side="right") - 1
    return VoteTable(np.zeros(len(log), dtype=np.int64), item, objects, log[:, 1], log[:, 2].astype(np.int8),
                     campaign.names)


def simulate_queue(campaign: Campaign, rule: StopRule, refit_every: int, policy: str = DEFAULT_POLICY,
                   held_out: Collection[str] = (), refit_growth: float = 0.0) -> QueueResult:
    """Run the campaign until no item is open: serve, vote, decide, refit as :func:`~cocotasks.stopping.refit_due`
    says (``refit_every`` counted votes, ``refit_growth``)."""
    live = np.array([n not in held_out for n in campaign.names])
    order = [row[live[row]] for row in campaign.order]  # the held-out get no live work
    available = np.array([len(o) for o in order])
    log = np.zeros((campaign.votes.size, 3), dtype=np.int64)
    used = 0
    annotators = np.zeros(campaign.n_items, dtype=np.int64)
    state = np.full(campaign.n_items, OPEN)
    log_odds = np.zeros(len(campaign.truth))
    least = np.full(campaign.n_items, 0.5)
    model: AnnotatorModel | None = None
    weights = np.zeros((len(campaign.names), 2))
    half_done: list[int] = []
    # completion-first serves the chosen item until it leaves the queue: its ballots up to the one that decides it
    # or makes a refit due are served in one step, with the same outcome as one at a time
    batch = policy == "completion-first"
    while (item := pick_next((state == OPEN) & (annotators < available), annotators, least, policy)) >= 0:
        first, last, n = campaign.start[item], campaign.start[item + 1], annotators[item]
        size = last - first
        workers = order[item][n:min(rule.max_annotators, available[item]) if batch else n + 1]
        votes = campaign.votes[first:last][:, workers].T  # one row per ballot
        after = log_odds[first:last] + np.cumsum(weights[workers[:, None], votes], axis=0)
        least_after = confidence(after).min(axis=1)
        decided = decide(n + 1 + np.arange(len(workers)), least_after, rule)
        due = np.broadcast_to(refit_due(model, used + size * np.arange(1, len(workers) + 1), refit_every,
                                        refit_growth), decided.shape)  # a scalar when no model is fitted yet
        stops = np.flatnonzero((decided != OPEN) | due)
        served = stops[0] + 1 if len(stops) else len(workers)
        end = used + size * served
        log[used:end, 0] = np.tile(np.arange(first, last), served)
        log[used:end, 1] = np.repeat(workers[:served], size)
        log[used:end, 2] = votes[:served].ravel()
        used = end
        annotators[item] += served
        if due[served - 1]:
            table = _vote_table(campaign, log[:used])
            model = fit_model(table)
            weights = model.vote_weights(campaign.names)
            voted = object_log_odds(table, model)  # every live vote counts: the table is its own counted()
            log_odds[:] = model.prior_log_odds
            log_odds[table.keys[:, 2]] = voted
            states = item_states(table, model, rule, voted)
            least[:] = confidence(model.prior_log_odds)
            least[states["image"]] = states["confidence"]
            state[:] = OPEN
            state[states["image"]] = states["state"].cat.codes
        else:
            log_odds[first:last] = after[served - 1]
            least[item], state[item] = least_after[served - 1], decided[served - 1]
        started = int(np.count_nonzero(annotators[state == OPEN]))
        half_done += [started + (state[item] != OPEN)] * (served - 1) + [started]
    counts = np.bincount(state, minlength=len(STATES))
    return QueueResult(export_accuracy(campaign, _vote_table(campaign, log[:used])),
                       float(annotators.sum() / campaign.n_items), annotators, np.array(half_done),
                       {name: int(counts[code]) for code, name in enumerate(STATES)})


def first_votes(campaign: Campaign, n: int) -> VoteTable:
    """The votes of each item's first ``n`` annotators of its serving order (a fixed K = n)."""
    objects = np.arange(len(campaign.truth))
    item = np.searchsorted(campaign.start, objects, side="right") - 1
    workers = campaign.order[item, :n]  # objects × n
    log = np.column_stack([np.repeat(objects, n), workers.ravel(),
                           np.take_along_axis(campaign.votes, workers, axis=1).ravel()])
    return _vote_table(campaign, log)


def export_accuracy(campaign: Campaign, table: VoteTable) -> float:
    """Accuracy against the truth of Dawid–Skene over ``table``, the campaign's votes (every object voted on)."""
    labels = np.zeros(len(campaign.truth), dtype=np.int8)
    labels[table.keys[:, 2]] = dawid_skene(table).labels
    return float((labels == campaign.truth).mean())
