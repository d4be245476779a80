"""The raw-votes file: one typed definition; a file that does not fit names its first bad entry."""

import orjson
import pytest

from cocotasks.io.errors import CocoTasksError
from cocotasks.io.votes import read_votes, write_votes
from cocotasks.vote_table import read_vote_table

BAD_VOTES = [
    ({"1": {"10": {"a": {"7": 1, "8": 0.0}}}}, r"1\.10\.a\.8: vote must be 0 or 1, got 0\.0"),
    ({"1": {"10": {"a": {"7": 1}, "b": {"7": 1, "x8": 1}}}}, r"1\.10\.b\.x8: expected an integer id, got 'x8'"),
    ({"1": {"10": {"a": {"7": "1"}}}}, r"1\.10\.a\.7: vote must be 0 or 1, got '1'"),
    ({"1": {"10": {"a": {"7": 2}}}}, r"1\.10\.a\.7: vote must be 0 or 1, got 2"),
    ({"1": {"10": {"a": {"7": True}}}}, r"1\.10\.a\.7: vote must be 0 or 1, got True"),
    ({"1": {"10": {"a": [1]}}}, r"1\.10\.a: expected \{ann_id: 0\|1\}"),
    ({"1": {"05": {}}}, r"1\.05: expected an integer id, got '05'"),
    ({"1": []}, r"1: expected \{image_id"),
    ([], "expected {task"),
    (b"", "file is empty"),
    (b"{", "not valid JSON"),
]


def _write(tmp_path, doc):
    path = tmp_path / "votes.json"
    path.write_bytes(doc if isinstance(doc, bytes) else orjson.dumps(doc))
    return path


def test_round_trip(tmp_path):
    votes = {3: {10: {"b": {7: 0, 8: 1}, "a": {7: 1}}}, 1: {4: {"c": {}}}}
    write_votes(tmp_path / "v.json", votes)
    assert orjson.loads((tmp_path / "v.json").read_bytes()) == {"3": {"10": {"b": {"7": 0, "8": 1}, "a": {"7": 1}}},
                                                                "1": {"4": {"c": {}}}}
    assert read_votes(tmp_path / "v.json") == votes
    assert read_vote_table(tmp_path / "v.json").object.tolist() == [7, 8, 7]


@pytest.mark.parametrize("doc, message", BAD_VOTES)
def test_bad_votes_name_the_first_bad_entry(tmp_path, doc, message):
    path = _write(tmp_path, doc)
    with pytest.raises(CocoTasksError, match=message) as info:
        read_votes(path)
    assert str(info.value).startswith(f"{path}: ")


def test_an_id_beyond_64_bits(tmp_path):
    path = _write(tmp_path, {"1": {"99999999999999999999": {"a": {"1": 1}}}})
    with pytest.raises(CocoTasksError, match="does not fit in 64 bits"):
        read_vote_table(path)
