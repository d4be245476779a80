"""Task files read into columns: the typed fast path and the per-item path agree on good and bad input."""

import numpy as np
import orjson
import pytest

from cocotasks.io import task_columns as columns_module
from cocotasks.io.errors import CocoTasksError
from cocotasks.io.task_columns import read_task_columns, task_columns
from cocotasks.io.task_files import read_task_file, write_task_file

from .fixtures import BAD_TASK_FILES, image, obj, task_data


def _good() -> dict:
    return task_data([obj(7, 1, 62, 10, 5, 20, 1), obj(8, 1, 47, 50, 40, 10, 0), obj(3, 2, 1, 0, 0, 5, 1)],
                     [image(1), image(2, 40, 30)])


def _as_lists(columns) -> dict:
    return {name: getattr(columns, name).tolist() for name in columns.__dataclass_fields__}


def test_columns_of_a_good_file(tmp_path):
    path = tmp_path / "task_1_test.json"
    write_task_file(path, _good())
    fast = read_task_columns(path)
    expected = {"image_ids": [1, 2], "ann_id": [7, 8, 3], "image_id": [1, 1, 2], "coco_category_id": [62, 47, 1],
                "label": [1, 0, 1]}
    assert _as_lists(fast) == expected
    assert (fast.ann_id.dtype, fast.label.dtype) == (np.int64, np.int8)
    assert _as_lists(task_columns(read_task_file(path), path)) == expected


def test_fast_path_is_taken_for_a_good_file(tmp_path, monkeypatch):
    path = tmp_path / "task_1_test.json"
    write_task_file(path, _good())

    def refuse(*args):
        raise AssertionError("per-item path taken for a good file")

    monkeypatch.setattr(columns_module, "validate_task_data", refuse)
    assert read_task_columns(path).ann_id.tolist() == [7, 8, 3]


@pytest.mark.parametrize("mutate, message", BAD_TASK_FILES)
def test_bad_files_fail_alike_on_both_paths(tmp_path, mutate, message):
    data = _good()
    mutate(data)
    path = tmp_path / "t.json"
    path.write_bytes(orjson.dumps(data))
    with pytest.raises(CocoTasksError) as per_item:
        read_task_file(path)
    with pytest.raises(CocoTasksError) as fast:
        read_task_columns(path)
    assert str(fast.value) == str(per_item.value)
    assert str(fast.value).startswith(f"{path}: ") and "\n" not in str(fast.value)


@pytest.mark.parametrize("text, message", [
    (b"", "file is empty"), (b"{", "not valid JSON"), (b"[]", "expected a COCO object at the top level"),
])
def test_unreadable_files_fail_alike_on_both_paths(tmp_path, text, message):
    path = tmp_path / "t.json"
    path.write_bytes(text)
    with pytest.raises(CocoTasksError, match=message) as fast:
        read_task_columns(path)
    with pytest.raises(CocoTasksError) as per_item:
        read_task_file(path)
    assert str(fast.value) == str(per_item.value)
    with pytest.raises(CocoTasksError, match="file not found"):
        read_task_columns(tmp_path / "absent.json")


def test_file_only_the_per_item_path_accepts(tmp_path):
    """An id written 5.0 and a box of booleans pass the task-file checks; msgspec refuses them."""
    data = _good()
    data["annotations"][0]["id"] = 7.0
    data["annotations"][1]["bbox"] = [True, True, True, True]
    path = tmp_path / "t.json"
    path.write_bytes(orjson.dumps(data))
    assert read_task_columns(path).ann_id.tolist() == [7, 8, 3]


def test_non_integer_id_that_the_checks_let_through(tmp_path):
    data = _good()
    data["annotations"][2]["COCO_category_id"] = "person"
    path = tmp_path / "t.json"
    path.write_bytes(orjson.dumps(data))
    with pytest.raises(CocoTasksError, match=r"t\.json: annotations: ids and COCO_category_id must be integers"):
        read_task_columns(path)


def test_id_beyond_int64_is_a_one_line_error(tmp_path):
    """msgspec decodes 2**63 as an int; the typed scan then leaves the file to the per-item way."""
    data = _good()
    data["annotations"][0]["id"] = 2**63
    path = tmp_path / "t.json"
    path.write_bytes(orjson.dumps(data))
    with pytest.raises(CocoTasksError, match=r"t\.json: annotations: ids and COCO_category_id must be integers"):
        read_task_columns(path)
