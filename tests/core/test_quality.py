import numpy as np
import pandas as pd
import pytest

from cocotasks.quality import (
    FLAG_RULE,
    QUALITY_COLUMNS,
    gold_accuracy,
    is_flagged,
    leave_one_out_agreement,
    quality_csv,
    quality_table,
)
from cocotasks.vote_table import VoteTable
from tests.core.test_aggregation import HAND


def test_leave_one_out_agreement_by_hand():
    table = VoteTable.from_votes(HAND)
    # a: object 1 others 2-2 tie (left out); 2: others 1 of 4 -> 0, a=0 agrees; 3: others 2 of 4 tie; 4: others
    # 2 of 4 tie; 5: others (b, e) tie; 6: tie -> one decided vote, agreed
    agreement = dict(zip(table.names, leave_one_out_agreement(table).tolist(), strict=True))
    assert agreement["a"] == pytest.approx(1.0)
    # e: object 1 others 3 of 4 -> 1 (e=0 no); 2: 0 of 4 (e=1 no); 3: 3 of 4 (no); 4: 1 of 4 -> 0 (e=1 no);
    # 5: a, b say 1 (e=0 no); 6: 0 of 2 (e=1 no)
    assert agreement["e"] == 0.0
    # d: 1: others 3/4 -> 1, d=0 no; 2: 1/4 -> 0 yes; 3: 2/4 tie; 4: 2/4 tie -> 1 of 2
    assert agreement["d"] == pytest.approx(0.5)


def test_gold_accuracy_and_flag_rule():
    gold = VoteTable.from_votes({3: {20: {"a": {7: 1, 8: 0}, "e": {7: 0, 8: 1}}, 21: {"a": {9: 1}, "e": {9: 1}}}})
    answers = {(3, 20, 7): 1, (3, 20, 8): 0, (3, 21, 9): 1}
    assert gold_accuracy(gold, answers) == {"a": (1.0, 2), "e": (pytest.approx(1 / 3), 2)}
    assert "1.2" in FLAG_RULE and "0.8" in FLAG_RULE
    assert is_flagged(5, 0.5, 0.6, None) and not is_flagged(4, 0.5, 0.6, None)  # too few jobs to judge
    assert not is_flagged(5, 0.7, 0.6, None)
    assert is_flagged(1, np.nan, np.nan, (0.7, 3)) and not is_flagged(1, np.nan, np.nan, (0.7, 2))


def test_quality_table_flags_the_contrarian():
    votes = {t: {i: {w: {100 * t + i: int((w != "e") == ((t + i) % 3 == 0))} for w in "abcde"} for i in range(8)}
             for t in (1, 2)}
    table = VoteTable.from_votes(votes)
    frame = quality_table(table, gold={"e": (0.25, 4), "g": (1.0, 3)}, seconds_per_job={"a": 12.5})
    assert list(frame.columns) == QUALITY_COLUMNS
    assert frame["annotator"].tolist() == ["e", "a", "b", "c", "d", "g"]
    assert frame["flagged"].tolist() == [True, False, False, False, False, False]
    row = frame.set_index("annotator").loc["a"]
    assert row["jobs"] == 16 and row["agreement"] == 1.0 and row["seconds_per_job"] == 12.5
    assert row["ds_sensitivity"] == pytest.approx(1.0) and row["ds_specificity"] == pytest.approx(1.0)
    csv = quality_csv(frame).splitlines()
    assert csv[0] == ",".join(QUALITY_COLUMNS)
    assert csv[1].startswith("e,16,0.000,") and csv[1].endswith(",0.250,,true")
    assert csv[-1] == "g,0,,,,1.000,,false"
    assert pd.isna(frame.set_index("annotator").loc["g", "agreement"])
