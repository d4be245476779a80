"""The stop-when-confident rule, by hand: posteriors of known annotators, item states, refits, which item next."""

from __future__ import annotations

import numpy as np
import pytest

from cocotasks.aggregation import DawidSkene, dawid_skene
from cocotasks.stopping import (
    CAPPED,
    OPEN,
    SETTLED,
    AnnotatorModel,
    StopRule,
    confidence,
    confusion,
    decide,
    fit_model,
    item_states,
    object_log_odds,
    pick_next,
    refit_due,
)
from cocotasks.vote_table import VoteTable

# a: sensitivity 0.9, specificity 0.8; b: 0.95, 0.9
CAREFUL = np.stack([confusion(0.9, 0.8), confusion(0.95, 0.9)])
# item (1, 10): both choose object 1 and leave object 2; item (1, 11): a chooses object 3, b leaves it
VOTES = {1: {10: {"a": {1: 1, 2: 0}, "b": {1: 1, 2: 0}}, 11: {"a": {3: 1}, "b": {3: 0}}}}


def model(prior: float = 0.5, names: tuple[str, ...] = ("a", "b")) -> AnnotatorModel:
    return AnnotatorModel(names, CAREFUL, np.array([1 - prior, prior]), confusion(0.5, 0.5), 0)


def test_two_careful_annotators_give_the_posterior_computed_by_hand() -> None:
    table = VoteTable.from_votes(VOTES)
    p = 1 / (1 + np.exp(-object_log_odds(table, model())))
    # both yes: odds (0.9 / 0.2) (0.95 / 0.1) = 42.75; both no: (0.1 / 0.8) (0.05 / 0.9) = 1 / 144; split: 4.5 / 18
    assert p.tolist() == pytest.approx([42.75 / 43.75, 1 / 145, 0.2])
    assert confidence(object_log_odds(table, model())).tolist() == pytest.approx([42.75 / 43.75, 144 / 145, 0.8])
    # a prior of 0.2 divides every odds by 4: the split becomes 1 / 16
    assert 1 / (1 + np.exp(-object_log_odds(table, model(0.2))[2])) == pytest.approx(1 / 17)


def test_an_item_settles_when_its_least_confident_object_reaches_c() -> None:
    table = VoteTable.from_votes(VOTES)
    states = item_states(table, model(), StopRule(2, 3, 0.95))
    assert states[["task", "image", "annotators"]].values.tolist() == [[1, 10, 2], [1, 11, 2]]
    assert states["confidence"].tolist() == pytest.approx([42.75 / 43.75, 0.8])  # the least confident object
    assert states["state"].tolist() == ["settled", "open"]
    assert item_states(table, model(), StopRule(2, 2, 0.95))["state"].tolist() == ["settled", "at the cap"]
    assert item_states(table, model(), StopRule(2, 3, 0.98))["state"].tolist() == ["open", "open"]
    assert item_states(table, model(), StopRule(3, 4, 0.95))["state"].tolist() == ["open", "open"]  # fewer than K
    given = item_states(table, model(), StopRule(2, 3, 0.95), object_log_odds(table, model()))
    assert given.equals(states)  # the caller's log-odds, as computed here
    with pytest.raises(ValueError, match="log_odds: 2 values for 3 objects"):
        item_states(table, model(), StopRule(2, 3, 0.95), np.zeros(2))


def test_decide_by_hand() -> None:
    rule = StopRule(3, 5, 0.9)
    assert decide(np.array([2, 3, 3, 5, 5, 4]), np.array([0.99, 0.95, 0.8, 0.8, 0.9, 0.89]), rule).tolist() == [
        OPEN, SETTLED, OPEN, CAPPED, SETTLED, OPEN]
    with pytest.raises(ValueError, match="K <= M"):
        StopRule(5, 3, 0.9)
    with pytest.raises(ValueError, match=r"\(0.5, 1\]"):
        StopRule(3, 5, 0.5)


def test_votes_that_do_not_count_are_left_out() -> None:
    table = VoteTable.from_votes(VOTES)
    suspended_b = VoteTable(table.task, table.image, table.object, table.annotator, table.vote, table.names,
                            suspended=np.array([False, True]))
    states = item_states(suspended_b, model(), StopRule(1, 3, 0.95))
    assert states["annotators"].tolist() == [1, 1]
    assert states["confidence"].tolist() == pytest.approx([0.9 / 1.1, 0.9 / 1.1])  # a alone: 4.5 and 1 / 4.5
    gold = VoteTable(table.task, table.image, table.object, table.annotator, table.vote, table.names,
                     gold=table.image == 11)
    assert item_states(gold, model(), StopRule(1, 3, 0.95))["image"].tolist() == [10]


def test_an_annotator_the_model_has_not_seen_votes_with_the_pooled_matrix() -> None:
    table = VoteTable.from_votes({1: {10: {"a": {1: 1, 2: 0}, "b": {1: 1}}}})  # a: 2 votes, b: 1
    fit = DawidSkene(np.zeros(2), np.array([0.5, 0.5]), CAREFUL, 1)
    fitted = AnnotatorModel.from_fit(table, fit)
    assert fitted.pooled == pytest.approx((2 * CAREFUL[0] + CAREFUL[1]) / 3)
    newcomer = VoteTable.from_votes({1: {12: {"c": {4: 1}}}})
    sensitivity, specificity = (2 * 0.9 + 0.95) / 3, (2 * 0.8 + 0.9) / 3
    assert object_log_odds(newcomer, fitted)[0] == pytest.approx(np.log(sensitivity / (1 - specificity)))


def test_the_fitted_model_reproduces_dawid_skene_over_the_counted_votes() -> None:
    rng = np.random.default_rng(3)
    truth = rng.random(300) < 0.3
    accuracy = np.array([0.95, 0.9, 0.92, 0.5, 0.97])
    votes: dict = {}
    for o in range(300):
        for w in rng.choice(5, 3, replace=False):
            votes.setdefault(1, {}).setdefault(o // 3, {}).setdefault(f"w{w}", {})[o] = int(
                truth[o] == (rng.random() < accuracy[w]))
    table = VoteTable.from_votes(votes)
    fitted, fit = fit_model(table), dawid_skene(table)
    assert fitted.votes == table.n_votes and fitted.names == table.names
    assert 1 / (1 + np.exp(-object_log_odds(table, fitted))) == pytest.approx(fit.posterior, abs=1e-3)
    # an annotator without counted votes is not in the model: the pooled matrix stands for them
    without_w4 = fit_model(table.select(table.annotator != table.names.index("w4")))
    assert "w4" not in without_w4.names and (without_w4.errors_of(("w4",)) == without_w4.pooled).all()

def test_refit_is_due_every_r_counted_votes() -> None:
    fitted = AnnotatorModel(("a",), CAREFUL[:1], np.array([0.5, 0.5]), CAREFUL[0], 100)
    assert refit_due(None, 0, 500)
    assert not refit_due(fitted, 199, 100) and refit_due(fitted, 200, 100)
    assert not refit_due(fitted, 200, 50, growth=1.5) and refit_due(fitted, 250, 50, growth=1.5)


def test_which_item_next_by_hand() -> None:
    candidates = np.array([True, True, True, False])
    annotators = np.array([3, 4, 4, 6])
    least = np.array([0.6, 0.9, 0.7, 0.5])
    assert pick_next(candidates, annotators, least, "completion-first") == 1  # the most annotators, first of a tie
    assert pick_next(candidates, annotators, least, "least-confident-first") == 0  # item 3 is not a candidate
    assert pick_next(np.zeros(4, dtype=bool), annotators, least) == -1
    with pytest.raises(ValueError, match="unknown policy"):
        pick_next(candidates, annotators, least, "random")
