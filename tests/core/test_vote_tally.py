import numpy as np
import pytest

from cocotasks.vote_tally import majority_labels, pair_agreement, tally, task_agreement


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
