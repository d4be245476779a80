"""Agreement measures against hand computation, statsmodels and the krippendorff package."""

from __future__ import annotations

import krippendorff
import numpy as np
import pytest
from statsmodels.stats.inter_rater import aggregate_raters, fleiss_kappa

from cocotasks.analysis.agreement import (
    annotator_agreement,
    dawid_skene_flips,
    fleiss,
    krippendorff_alpha,
    object_frame,
)
from cocotasks.vote_table import VoteTable, consistency, pair_agreement


def _votes(matrix: np.ndarray, task: int = 1) -> VoteTable:
    """The vote table of an objects × annotators matrix (NaN = no vote), one image, object i = row i."""
    votes: dict = {}
    for i, row in enumerate(matrix):
        for j, v in enumerate(row):
            if v == v:
                votes.setdefault(f"r{j}", {})[i] = int(v)
    return VoteTable.from_votes({task: {1: votes}})


def _counts(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return _votes(matrix).counts()


def test_pair_agreement_by_hand():
    # 5 votes, 3 yes: pairs agreeing 3*2 + 2*1 = 8 of 20
    assert pair_agreement(np.array([5, 5, 5, 2]), np.array([3, 5, 0, 1])).tolist() == pytest.approx([0.4, 1, 1, 0])


def test_object_frame_majority_by_hand_rule():
    rng = np.random.default_rng(4)
    matrix = np.where(rng.random((200, 6)) < 0.2, np.nan, (rng.random((200, 6)) < 0.45).astype(float))
    counts = object_frame(_votes(matrix))
    assert counts["majority"].dtype == np.int8 and (2 * counts["k"] == counts["n"]).any()  # ties present
    assert counts["ann_id"].tolist() == list(range(200))
    assert counts["majority"].tolist() == (2 * np.nansum(matrix, 1) > (matrix == matrix).sum(1)).astype(int).tolist()


def test_consistency_equals_statsmodels_observed_agreement():
    rng = np.random.default_rng(3)
    matrix = (rng.random((300, 5)) < 0.3).astype(float)
    counts = _counts(matrix)
    table, _ = aggregate_raters(matrix.astype(int))
    # Randolph's kappa with 2 categories is 2·P_observed − 1
    observed = (fleiss_kappa(table, method="randolph") + 1) / 2
    assert consistency(*counts) == pytest.approx(observed)
    kappa, used, raters = fleiss(*counts)
    assert (used, raters) == (300, 5)
    assert kappa == pytest.approx(fleiss_kappa(table, method="fleiss"))


def test_fleiss_uses_objects_with_complete_votes_only():
    matrix = np.array([[1, 1, 1], [0, 1, 0], [0, 0, 0], [1, 1, np.nan]])
    kappa, used, raters = fleiss(*_counts(matrix))
    assert (used, raters) == (3, 3)
    assert kappa == pytest.approx(fleiss_kappa(aggregate_raters(matrix[:3].astype(int))[0]))


def test_krippendorff_with_missing_votes_matches_reliability_matrix():
    rng = np.random.default_rng(4)
    matrix = (rng.random((200, 5)) < 0.4).astype(float)
    matrix[rng.random(matrix.shape) < 0.2] = np.nan
    expected = krippendorff.alpha(reliability_data=matrix.T, level_of_measurement="nominal")
    assert krippendorff_alpha(*_counts(matrix)) == pytest.approx(expected)


def test_undefined_agreement_is_nan():
    counts = _counts(np.zeros((4, 3)))
    assert consistency(*counts) == 1.0
    assert np.isnan(fleiss(*counts)[0]) and np.isnan(krippendorff_alpha(*counts))


def test_annotator_agreement_with_majority_of_others():
    matrix = np.array([[1, 1, 1], [0, 1, 0], [0, 0, 0], [1, 1, 1], [1, 0, 1]])
    votes = _votes(matrix)
    table = annotator_agreement(votes).set_index("annotator")
    # r1 is outvoted on objects 1 and 4; r0 and r2 are always with the majority of the others
    assert table.index[0] == "r1"
    assert table.loc["r1", "agreement"] == pytest.approx(3 / 5)
    assert table.loc["r0", "agreement"] == 1.0 and table.loc["r2", "agreement"] == 1.0
    # r1 said yes 3/5 and so did the others' majority: p_e = 0.6·0.6 + 0.4·0.4
    assert table.loc["r1", "kappa"] == pytest.approx((0.6 - 0.52) / 0.48)


def test_dawid_skene_trusts_reliable_annotators():
    rng = np.random.default_rng(0)
    truth = rng.random(400) < 0.3
    good = np.repeat(truth[:, None], 2, axis=1)
    noisy = rng.random((400, 3)) < 0.5
    matrix = np.hstack([good, noisy]).astype(float)
    votes = _votes(matrix)
    counts = object_frame(votes)
    summary, flipped = dawid_skene_flips(votes)
    overall = summary.set_index("task").loc["overall"]
    assert overall["flips"] == len(flipped) == overall["to_preferred"] + overall["to_not_preferred"]
    assert overall["majority_preferred"] == counts["majority"].sum()
    majority_errors = (counts["majority"].to_numpy() != truth).sum()
    ds = counts["majority"].to_numpy().copy()
    ds[flipped["ann_id"].to_numpy()] = flipped["dawid_skene"].to_numpy()
    assert overall["flips"] > 0 and (ds != truth).sum() < majority_errors / 4
