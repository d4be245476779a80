"""Qualification by hand: the first N gold jobs score each annotator; below P their votes never count."""

from __future__ import annotations

import numpy as np
import pytest

from cocotasks.qualification import (
    QualificationRule,
    first_gold_jobs,
    hold_out,
    next_job_is_gold,
    qualification,
)
from cocotasks.vote_table import VoteTable

# gold images 102, 100, 101 (in this order of submission) and the live image 10
VOTES = {1: {102: {"a": {5: 1}},
             100: {"a": {1: 1, 2: 0}, "q": {1: 1, 2: 0}, "r": {1: 0, 2: 1}, "c": {1: 1, 2: 0}, "d": {1: 0, 2: 0}},
             101: {"a": {3: 0, 4: 1}, "q": {3: 0, 4: 0}, "r": {3: 0, 4: 0}, "d": {3: 1, 4: 1}},
             10: {name: {9: 1} for name in "aqrcde"}}}
ANSWERS = {(1, 100, 1): 1, (1, 100, 2): 0, (1, 101, 3): 0, (1, 101, 4): 0, (1, 102, 5): 0}
RULE = QualificationRule(jobs=2, pass_score=0.75)


def table() -> VoteTable:
    raw = VoteTable.from_votes(VOTES)
    return VoteTable(raw.task, raw.image, raw.object, raw.annotator, raw.vote, raw.names, gold=raw.image >= 100)


def test_each_annotators_first_n_gold_jobs_in_submission_order() -> None:
    first = first_gold_jobs(table(), 2)
    a = first.names.index("a")
    assert first.object[first.annotator == a].tolist() == [5, 1, 2]  # 102 then 100; 101 is a's third gold job
    assert len(first.vote) == 3 + 3 * 4 + 2  # a: 102, 100; q, r, d: 100, 101; c: 100


def test_status_by_hand() -> None:
    frame = qualification(table(), ANSWERS, RULE, admitted={"d"}).set_index("annotator")
    # a: 0 of 1 then 2 of 2 = 2/3 (by its ids, 100 and 101, it would pass with 3/4); q: 4/4; r: 2/4; d: 1/4
    assert frame["score"].to_dict() == pytest.approx({"a": 2 / 3, "c": 1.0, "d": 0.25, "e": np.nan, "q": 1.0,
                                                      "r": 0.5}, nan_ok=True)
    assert frame["gold_jobs"].to_dict() == {"a": 2, "c": 1, "d": 2, "e": 0, "q": 2, "r": 2}
    assert frame["status"].to_dict() == {"a": "not qualified", "c": "pending", "d": "admitted", "e": "pending",
                                         "q": "qualified", "r": "not qualified"}


def test_only_qualified_and_admitted_votes_count() -> None:
    votes = table()
    status = qualification(votes, ANSWERS, RULE, admitted={"d"}).set_index("annotator")["status"].to_dict()
    counted = hold_out(votes, status).counted()
    assert sorted(counted.names[w] for w in set(counted.annotator.tolist())) == ["d", "q"]
    assert counted.object.tolist() == [9, 9]
    assert votes.counted().n_votes == 6  # without qualification every live vote counts


def test_the_first_n_jobs_are_gold() -> None:
    assert [next_job_is_gold(done, RULE) for done in range(4)] == [True, True, False, False]
    with pytest.raises(ValueError, match="N >= 1"):
        QualificationRule(0, 0.8)
