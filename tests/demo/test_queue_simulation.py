"""The simulated queue on a campaign small enough to follow: 40 items of one object, every order a, b, c, d."""

from __future__ import annotations

import numpy as np
import pytest

from cocotasks import stopping
from cocotasks.demo import queue_simulation
from cocotasks.demo.queue_simulation import Campaign, simulate_queue
from cocotasks.stopping import StopRule

NAMES = ("a", "b", "c", "d")
ITEMS = 40
TRUTH = [{10 + i: i % 2} for i in range(ITEMS)]


def campaign() -> Campaign:
    """Everyone votes the truth, except on the last item, where b says the opposite."""
    ballots = [{n: {10 + i: int(i % 2 if (i, n) != (ITEMS - 1, "b") else 1 - i % 2)} for n in NAMES}
               for i in range(ITEMS)]
    return Campaign.from_ballots(NAMES, ballots, TRUTH, [["a", "b", "c", "d"]] * (ITEMS - 1) + [["a", "b", "d", "c"]])


def test_the_campaign_arrays() -> None:
    built = campaign()
    assert built.start.tolist() == list(range(ITEMS + 1)) and built.truth[:4].tolist() == [0, 1, 0, 1]
    assert built.votes[ITEMS - 1].tolist() == [1, 0, 1, 1] and built.votes[4].tolist() == [0, 0, 0, 0]
    assert built.order[ITEMS - 1].tolist() == [0, 1, 3, 2]


def test_agreeing_items_settle_at_k_and_the_split_one_takes_annotators_until_confident() -> None:
    result = simulate_queue(campaign(), StopRule(2, 4, 0.9), refit_every=10)
    # a and b split on the last item; d, then c agree with a: 3 against 1 settles it
    assert result.annotators.tolist() == [2] * (ITEMS - 1) + [4] and result.accuracy == 1.0
    assert result.states == {"open": 0, "settled": ITEMS, "at the cap": 0}
    assert result.votes_per_item == (2 * ITEMS + 2) / ITEMS
    capped = simulate_queue(campaign(), StopRule(2, 3, 0.9), refit_every=10)
    assert capped.annotators[-1] == 3 and capped.states == {"open": 0, "settled": ITEMS - 1, "at the cap": 1}


def test_the_held_out_get_no_live_work() -> None:
    held = simulate_queue(campaign(), StopRule(2, 4, 0.9), refit_every=10, held_out={"c", "d"})
    assert held.annotators[-1] == 2  # the split needs a third annotator, and nobody is left
    assert held.states == {"open": 1, "settled": ITEMS - 1, "at the cap": 0}


def test_completion_first_keeps_one_item_half_done_where_least_confident_first_starts_them_all() -> None:
    completion = simulate_queue(campaign(), StopRule(2, 4, 0.9), 10, "completion-first")
    breadth = simulate_queue(campaign(), StopRule(2, 4, 0.9), 10, "least-confident-first")
    assert np.array_equal(completion.half_done, [1, 0] * (ITEMS - 1) + [1, 1, 1, 0])  # one item at a time
    assert breadth.half_done.max() > ITEMS / 2 and breadth.accuracy == completion.accuracy == 1.0


def test_each_refit_computes_the_objects_log_odds_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """A refit's log-odds serve both the queue's running sums and the items' states: one computation a refit."""
    calls = {"fits": 0, "log_odds": 0}
    fit, log_odds = stopping.fit_model, stopping.object_log_odds

    def fitted(*args: object) -> stopping.AnnotatorModel:
        calls["fits"] += 1
        return fit(*args)

    def computed(*args: object) -> np.ndarray:
        calls["log_odds"] += 1
        return log_odds(*args)

    monkeypatch.setattr(queue_simulation, "fit_model", fitted)
    for module in (queue_simulation, stopping):
        monkeypatch.setattr(module, "object_log_odds", computed)
    result = simulate_queue(campaign(), StopRule(2, 4, 0.9), refit_every=10)
    assert result.annotators.tolist() == [2] * (ITEMS - 1) + [4]
    # 82 ballots: the first fit after the first one, then every 10 more (after 11, 21, ..., 81)
    assert calls["fits"] == 9 and calls["log_odds"] == calls["fits"]
