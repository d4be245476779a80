import warnings

import numpy as np
import pandas as pd
import pytest

from cocotasks.aggregation import aggregate, dawid_skene
from cocotasks.vote_table import VoteTable, nested

# task 1, image 10, objects 1..4; five annotators; "e" always says the opposite of a, b, c
HAND = {1: {10: {"a": {1: 1, 2: 0, 3: 1, 4: 0}, "b": {1: 1, 2: 0, 3: 1, 4: 1}, "c": {1: 1, 2: 0, 3: 0, 4: 0},
                 "d": {1: 0, 2: 0, 3: 1, 4: 0}, "e": {1: 0, 2: 1, 3: 0, 4: 1}}},
        2: {11: {"a": {5: 1, 6: 0}, "b": {5: 1, 6: 0}, "e": {5: 0, 6: 1}}}}


def _crowdkit(table: VoteTable):
    aggregation = pytest.importorskip("crowdkit.aggregation", reason="crowd-kit (the test extra) is not installed")
    frame = pd.DataFrame({"task": table.item, "worker": table.annotator, "label": table.vote.astype(np.int64)})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return aggregation.DawidSkene(n_iter=100).fit(frame)


def test_vote_table_counts_majority_and_shares_by_hand():
    table = VoteTable.from_votes(HAND)
    assert table.keys.tolist() == [[1, 10, 1], [1, 10, 2], [1, 10, 3], [1, 10, 4], [2, 11, 5], [2, 11, 6]]
    assert table.names == ("a", "b", "c", "d", "e")
    yes, total = table.counts()
    assert yes.tolist() == [3, 1, 3, 2, 2, 1] and total.tolist() == [5, 5, 5, 5, 3, 3]
    assert table.majority(3).tolist() == [1, 0, 1, 0, 0, 0]
    assert table.majority().tolist() == [1, 0, 1, 0, 1, 0]
    assert table.majority(3, k=5).tolist() == [1, 0, 1, 0, 0, 0]  # five votes: the threshold stays 3
    assert table.majority(2, k=3).tolist() == [1, 0, 1, 0, 1, 0]  # 5 votes, k 3: one more needed (3 of 5)
    assert table.vote_share().tolist() == pytest.approx([0.6, 0.2, 0.6, 0.4, 2 / 3, 1 / 3])


def test_dawid_skene_matches_crowdkit_on_the_hand_fixture():
    table = VoteTable.from_votes(HAND)
    fit, reference = dawid_skene(table), _crowdkit(table)
    assert fit.posterior == pytest.approx(reference.probas_[1].sort_index().to_numpy(), abs=1e-9)
    assert fit.prior == pytest.approx(reference.priors_.sort_index().to_numpy(), abs=1e-9)
    for (w, label), row in reference.errors_.iterrows():
        assert fit.errors[w, label] == pytest.approx(row.sort_index().to_numpy(), abs=1e-9)
    assert fit.iterations == len(reference.loss_history_)
    assert fit.labels.tolist() == reference.labels_.sort_index().tolist()
    # e contradicts everyone: Dawid–Skene learns it and so keeps object 5, which the majority of 3 rejects
    e = table.names.index("e")
    assert fit.sensitivity[e] + fit.specificity[e] < 0.5
    assert fit.labels.tolist() == [1, 0, 1, 0, 1, 0]


def test_dawid_skene_matches_crowdkit_on_a_random_campaign():
    rng = np.random.default_rng(1)
    truth = rng.random(400) < 0.3
    accuracy = np.array([0.95, 0.9, 0.85, 0.5, 0.1, 0.97])
    votes: dict = {}
    for o in range(400):
        for w in rng.choice(6, 4, replace=False):
            votes.setdefault(1 + o % 3, {}).setdefault(o // 4, {}).setdefault(f"w{w}", {})[o] = int(
                truth[o] == (rng.random() < accuracy[w]))
    table = VoteTable.from_votes(votes)
    fit, reference = dawid_skene(table), _crowdkit(table)
    assert fit.posterior == pytest.approx(reference.probas_[1].sort_index().to_numpy(), abs=1e-8)
    assert fit.iterations == len(reference.loss_history_)
    truth = truth[table.keys[:, 2]]  # items are sorted by (task, image, object)
    assert (fit.labels == truth).mean() > (table.majority() == truth).mean() + 0.05


def test_aggregate_and_nested_soft_labels():
    table = VoteTable.from_votes(HAND)
    labels, p = aggregate(table, "majority", 3)
    assert labels.tolist() == [1, 0, 1, 0, 0, 0]
    soft = nested(table.keys, p)
    assert soft[1][10] == pytest.approx({1: 0.6, 2: 0.2, 3: 0.6, 4: 0.4}) and soft[2][11][5] == pytest.approx(2 / 3)
    labels, p = aggregate(table, "dawid-skene")
    assert labels.tolist() == dawid_skene(table).labels.tolist() and p[4] > 0.5
    with pytest.raises(ValueError, match="unknown aggregation"):
        aggregate(table, "mean")


def test_by_task_splits_items_and_votes():
    table = VoteTable.from_votes(HAND)
    parts = list(table.by_task())
    assert [(task, items) for task, items, _ in parts] == [(1, slice(0, 4)), (2, slice(4, 6))]
    second = parts[1][2]
    assert second.keys.tolist() == [[2, 11, 5], [2, 11, 6]] and second.counts()[0].tolist() == [2, 1]
    assert sorted(second.item.tolist()) == [0, 0, 0, 1, 1, 1]
