import numpy as np
import pytest

from cocotasks.aggregation import VoteTable
from cocotasks.quality import others_majority
from cocotasks.vote_tally import majority, majority_labels, pair_agreement, tally, task_agreement


def test_pair_agreement_by_hand():
    assert pair_agreement(5, 5) == 1.0 and pair_agreement(5, 0) == 1.0
    assert pair_agreement(5, 3) == pytest.approx((3 * 2 + 2 * 1) / 20)
    assert pair_agreement(5, 4) == pytest.approx(12 / 20)
    assert np.isnan(pair_agreement(1, 1))
    assert pair_agreement(np.array([5, 2]), np.array([3, 1])).tolist() == pytest.approx([0.4, 0.0])


def test_majority_default_is_more_than_half_and_min_votes_counts_yes():
    votes = {7: {"a": {1: 1, 2: 0}, "b": {1: 1, 2: 1}, "c": {1: 1, 2: 0}, "d": {1: 0, 2: 1}, "e": {1: 0, 2: 0}}}
    assert tally(votes) == {1: (3, 5), 2: (2, 5)}
    assert majority_labels(votes) == {1: 1, 2: 0}
    assert majority_labels(votes, 2) == {1: 1, 2: 1}
    assert majority_labels({7: {"a": {9: 1}, "b": {9: 0}}}) == {9: 0}  # a tie is not a majority


def test_task_agreement_averages_objects_with_two_votes():
    # object 1: 3 yes of 5 -> 0.4; object 2: 5 of 5 -> 1; object 3: one vote, left out
    votes = {1: {"a": {1: 1, 2: 1}, "b": {1: 1, 2: 1}, "c": {1: 1, 2: 1}, "d": {1: 0, 2: 1}, "e": {1: 0, 2: 1}},
             2: {"a": {3: 1}}}
    assert task_agreement(votes) == pytest.approx(0.7)
    assert task_agreement({1: {"a": {3: 0}}}) is None and task_agreement({}) is None


def test_the_majority_rule_by_hand():
    yes, total = np.array([3, 2, 1, 0, 4, 3, 4, 5]), np.array([5, 5, 2, 0, 7, 6, 8, 9])
    assert majority(yes, total).tolist() == [1, 0, 0, 0, 1, 0, 0, 1]  # more than half; ties and no votes: 0
    assert majority(yes, total).dtype == np.int8
    assert majority(yes, total, 3).tolist() == [1, 0, 0, 0, 1, 1, 1, 1]
    # k = 5: n = 6, 7 need 4; n = 8, 9 need 5 (one more vote per two annotators beyond k, rounded up)
    assert majority(yes, total, 3, k=5).tolist() == [1, 0, 0, 0, 1, 0, 0, 1]


def test_tally_counts_in_the_order_objects_were_first_voted_on():
    votes = {3: {"a": {9: 1, 4: 0}}, 1: {"a": {7: 1}, "b": {7: 1}}, 2: {"c": {9: 0, 5: 1}}}
    assert list(tally(votes).items()) == [(9, (1, 2)), (4, (0, 1)), (7, (2, 2)), (5, (1, 1))]
    assert tally({}) == {} and majority_labels({}) == {}


def test_every_majority_of_core_is_the_one_rule():
    """The vote table, the per-task labels and the leave-one-out majority of the quality table agree with
    :func:`majority` on a random campaign with ties, missing votes and objects seen by 1 to 6 annotators."""
    rng = np.random.default_rng(5)
    votes = {task: {image: {f"w{w}": {100 * image + a: int(rng.random() < 0.4) for a in range(4)}
                            for w in rng.choice(8, rng.integers(1, 7), replace=False)}
                    for image in range(30 * task, 30 * task + 30)} for task in (1, 2)}
    table = VoteTable.from_votes(votes)
    yes, total = table.counts()
    for min_votes, k in ((None, None), (3, None), (3, 5), (2, 3)):
        expected = majority(yes, total, min_votes, k)
        assert table.majority(min_votes, k).tolist() == expected.tolist()
        if k is None:
            labels = {ann: label for task in votes for ann, label in majority_labels(votes[task], min_votes).items()}
            assert [labels[ann] for ann in table.keys[:, 2].tolist()] == expected.tolist()
    assert 0 < majority(yes, total).sum() < table.n_items and (2 * yes == total).any()
    decided, others = others_majority(yes[table.item], total[table.item], table.label)
    assert others.tolist() == majority(yes[table.item] - table.label, total[table.item] - 1).tolist()
    assert not decided[total[table.item] == 1].any()
