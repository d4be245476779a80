"""Raw votes read into columns: the typed fast path and the per-item path agree on good and bad input."""

import orjson
import pytest

from cocotasks.io import votes as votes_module
from cocotasks.io.errors import CocoTasksError
from cocotasks.io.votes import read_vote_columns, read_votes, vote_columns, votes_table

BAD_VOTES = [
    ({"1": {"10": {"a": {"7": 1, "8": 0.0}}}}, r"1\.10\.a\.8: vote must be 0 or 1, got 0\.0"),
    ({"1": {"10": {"a": {"7": 1}, "b": {"7": 1, "x8": 1}}}}, r"1\.10\.b\.x8: expected an integer id"),
    ({"1": {"10": {"a": {"7": "1"}}}}, r"1\.10\.a\.7: vote must be 0 or 1, got '1'"),
    ({"1": {"10": {"a": {"7": 2}}}}, r"1\.10\.a\.7: vote must be 0 or 1, got 2"),
    ({"1": {"10": {"a": [1]}}}, r"1\.10\.a: expected \{ann_id: 0\|1\}"),
    ({"1": {"x": {}}}, r"1\.x: expected an integer id"),
    ({"1": []}, r"1: expected \{image_id"),
    ([], "expected {task"),
]


def _as_lists(columns) -> dict:
    return {name: (value.tolist() if hasattr(value, "tolist") else value)
            for name, value in vars(columns).items()}


def _write(tmp_path, doc) -> object:
    path = tmp_path / "votes.json"
    path.write_bytes(orjson.dumps(doc))
    return path


def test_columns_of_a_good_file(tmp_path, monkeypatch):
    doc = {"3": {"10": {"b": {"7": 0, "8": 1}, "a": {"7": 1, "8": 1}}, "11": {"a": {"9": 1}}}, "1": {"4": {"c": {}}}}
    path = _write(tmp_path, doc)
    monkeypatch.setattr(votes_module, "_groups", None)  # the per-item walk must not run
    fast = read_vote_columns(path)
    expected = {"task": [3, 3, 3, 1], "image_id": [10, 10, 11, 4], "annotator": ["b", "a", "a", "c"],
                "size": [2, 2, 1, 0], "ann_id": [7, 8, 7, 8, 9], "vote": [0, 1, 1, 1, 1], "distinct": True}
    assert _as_lists(fast) == expected
    assert read_votes(path) == {3: {10: {"b": {7: 0, 8: 1}, "a": {7: 1, 8: 1}}, 11: {"a": {9: 1}}}, 1: {4: {"c": {}}}}
    monkeypatch.undo()
    assert _as_lists(vote_columns(orjson.loads(path.read_bytes()), path)) == {**expected, "distinct": False}


def test_per_item_path_for_what_msgspec_refuses(tmp_path):
    """A vote ``true``, an id ``"05"`` and a key ``"-0"`` go the per-item way and read as before."""
    path = _write(tmp_path, {"1": {"10": {"a": {"7": True, "05": 0}}, "-0": {"a": {"0": 1, "-0": 0}}}})
    columns = read_vote_columns(path)
    assert _as_lists(columns) == {"task": [1, 1], "image_id": [10, 0], "annotator": ["a", "a"], "size": [2, 2],
                                  "ann_id": [7, 5, 0, 0], "vote": [1, 0, 1, 0], "distinct": False}
    assert read_votes(path) == {1: {10: {"a": {7: 1, 5: 0}}, 0: {"a": {0: 0}}}}


@pytest.mark.parametrize("doc, message", BAD_VOTES)
def test_bad_votes_fail_alike_on_both_paths(tmp_path, doc, message):
    path = _write(tmp_path, doc)
    errors = []
    for read in (read_vote_columns, lambda p: vote_columns(orjson.loads(p.read_bytes()), p), read_votes):
        with pytest.raises(CocoTasksError, match=message) as info:
            read(path)
        errors.append(str(info.value))
    assert errors[0] == errors[1] == errors[2] and errors[0].startswith(f"{path}: ")


@pytest.mark.parametrize("text, message", [(b"", "file is empty"), (b"{", "not valid JSON")])
def test_unreadable_votes(tmp_path, text, message):
    path = tmp_path / "votes.json"
    path.write_bytes(text)
    with pytest.raises(CocoTasksError, match=message):
        read_vote_columns(path)


def test_votes_table_joins_files_in_order():
    first = vote_columns({1: {10: {"b": {7: 0}, "a": {7: 1}}}})
    second = vote_columns({1: {11: {"c": {8: 1}, "a": {8: 0}}}})
    table = votes_table([first, second])
    assert table.to_dict("list") == {"task": [1, 1, 1, 1], "image_id": [10, 10, 11, 11],
                                     "annotator": ["b", "a", "c", "a"], "ann_id": [7, 7, 8, 8], "vote": [0, 1, 1, 0]}
    assert list(table["annotator"].cat.categories) == ["b", "a", "c"]
    assert list(table.dtypes.astype(str)) == ["int64", "int64", "category", "int64", "int8"]
