"""The vote table: columns, items, the tally and the rules on it, ballot expansion and the suspended filter."""

import numpy as np
import pytest

from cocotasks.vote_table import (
    FEW,
    VoteTable,
    consistency,
    expand_ballots,
    least_agreed_share,
    majority,
    pair_agreement,
)

VOTES = {3: {10: {"b": {7: 0, 8: 1}, "a": {7: 1, 8: 1}}, 11: {"a": {9: 1}}}, 1: {4: {"c": {}, "b": {5: 1}}}}


def test_columns_in_file_order_and_items_sorted():
    table = VoteTable.from_votes(VOTES)
    assert table.task.tolist() == [3, 3, 3, 3, 3, 1] and table.image.tolist() == [10, 10, 10, 10, 11, 4]
    assert table.object.tolist() == [7, 8, 7, 8, 9, 5] and table.vote.tolist() == [0, 1, 1, 1, 1, 1]
    assert table.names == ("b", "a") and table.annotator.tolist() == [0, 0, 1, 1, 1, 0]  # "c" cast no vote
    assert table.keys.tolist() == [[1, 4, 5], [3, 10, 7], [3, 10, 8], [3, 11, 9]]
    assert table.item.tolist() == [1, 2, 1, 2, 3, 0]
    yes, total = table.counts()
    assert yes.tolist() == [1, 1, 2, 1] and total.tolist() == [1, 2, 2, 1]
    assert [(t, s) for t, s in table.task_items()] == [(1, slice(0, 1)), (3, slice(1, 4))]
    assert table.to_votes() == {**VOTES, 1: {4: {"b": {5: 1}}}}  # the empty ballot casts no vote
    task_3 = dict((t, part) for t, _, part in table.by_task())[3]
    assert task_3.keys.tolist() == table.keys[1:].tolist() and task_3.counts()[0].tolist() == [1, 2, 1]



def test_a_large_table_keys_its_items_as_a_small_one():
    """Past FEW votes (the table repeated) the items come from one sort of the triples: the same keys and rows as
    a small table's sorted set, by task, image, then object (crowd ids beyond 32 bits included)."""
    copies = FEW // 6 + 1
    votes = {task: {image: {f"{name}{n}": dict(ballot) for name, ballot in ballots.items() for n in range(copies)}
                    for image, ballots in images.items()} for task, images in VOTES.items()}
    votes[3][11]["a0"].update({900100000009: 0, 2: 1})
    table = VoteTable.from_votes(votes)
    assert table.n_votes >= FEW
    assert table.keys.tolist() == [[1, 4, 5], [3, 10, 7], [3, 10, 8], [3, 11, 2], [3, 11, 9], [3, 11, 900100000009]]
    expected = {(1, 4, 5): 0, (3, 10, 7): 1, (3, 10, 8): 2, (3, 11, 2): 3, (3, 11, 9): 4, (3, 11, 900100000009): 5}
    triples = zip(table.task.tolist(), table.image.tolist(), table.object.tolist(), strict=True)
    assert table.item.tolist() == [expected[t] for t in triples]
    assert table.counts()[1].tolist() == [copies, 2 * copies, 2 * copies, 1, copies, 1]

def test_pair_agreement_and_consistency_by_hand():
    assert pair_agreement(5, 5) == 1.0 and pair_agreement(5, 3) == pytest.approx((3 * 2 + 2 * 1) / 20)
    assert np.isnan(pair_agreement(1, 1))
    # objects: 3 yes of 5 -> 0.4; 5 of 5 -> 1; one vote: left out
    assert consistency(np.array([3, 5, 1]), np.array([5, 5, 1])) == pytest.approx(0.7)
    assert np.isnan(consistency(np.array([1]), np.array([1])))
    votes = {1: {"a": {1: 1, 2: 1}, "b": {1: 1, 2: 1}, "c": {1: 1, 2: 1}, "d": {1: 0, 2: 1}, "e": {1: 0, 2: 1}},
             2: {"a": {3: 1}}}
    assert consistency(*VoteTable.from_votes({1: votes}).counts()) == pytest.approx(0.7)


def test_the_majority_rule_by_hand():
    yes, total = np.array([3, 2, 1, 0, 4, 3, 4, 5]), np.array([5, 5, 2, 0, 7, 6, 8, 9])
    assert majority(yes, total).tolist() == [1, 0, 0, 0, 1, 0, 0, 1]  # more than half; ties and no votes: 0
    assert majority(yes, total).dtype == np.int8
    assert majority(yes, total, 3).tolist() == [1, 0, 0, 0, 1, 1, 1, 1]
    # k = 5: n = 6, 7 need 4; n = 8, 9 need 5 (one more vote per two annotators beyond k, rounded up)
    assert majority(yes, total, 3, k=5).tolist() == [1, 0, 0, 0, 1, 0, 0, 1]


def test_others_majority_leaves_the_vote_out():
    # object 1: a, b yes, c no -> for c the others (2 yes) decide 1; for a the others tie (1-1): undecided
    table = VoteTable.from_votes({1: {10: {"a": {1: 1, 2: 0}, "b": {1: 1, 2: 0}, "c": {1: 0, 2: 0}}}})
    decided, others = table.others_majority()
    assert table.object.tolist() == [1, 2, 1, 2, 1, 2]
    assert decided.tolist() == [False, True, False, True, True, True]
    assert others[decided].tolist() == [0, 0, 1, 0]


def test_expand_ballots_and_the_suspended_filter():
    objects = {5: [1, 2, 3], 6: [4]}
    table = expand_ballots([1, 1, 1, 2], [5, 5, 6, 6], ["x", "y", "x", "z"], [[2], [], [4], [4]], objects,
                           gold=[False, False, False, True], suspended={"y"})
    assert table.object.tolist() == [1, 2, 3, 1, 2, 3, 4, 4] and table.vote.tolist() == [0, 1, 0, 0, 0, 0, 1, 1]
    assert table.names == ("x", "y", "z") and table.suspended.tolist() == [False, True, False]
    counted = table.counted()  # y suspended, z's vote on a gold item
    assert counted.object.tolist() == [1, 2, 3, 4] and counted.vote.tolist() == [0, 1, 0, 1]
    assert least_agreed_share(table.select(table.image == 5)) == pytest.approx(0.5)
    assert least_agreed_share(counted.select(counted.image == 6)) == 1.0
    assert least_agreed_share(counted.select(counted.image == 7)) == 1.0  # no votes
    three_two = VoteTable.from_votes({1: {10: {"a": {1: 1, 2: 0}, "b": {1: 1, 2: 0}, "c": {1: 1, 2: 1},
                                               "d": {1: 0, 2: 0}, "e": {1: 0, 2: 0}}}})
    assert least_agreed_share(three_two) == pytest.approx(0.6)  # object 1 splits 3-2, object 2 4-1


def test_concat_renumbers_annotators_and_keeps_flags():
    first = VoteTable.from_votes({1: {10: {"b": {7: 0}, "a": {7: 1}}}})
    second = expand_ballots([1], [11], ["a"], [[8]], {11: [8]}, suspended={"a"})
    both = VoteTable.concat([first, second])
    assert both.names == ("b", "a") and both.annotator.tolist() == [0, 1, 1]
    assert both.suspended.tolist() == [False, True] and both.counted().vote.tolist() == [0]
