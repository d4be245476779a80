import orjson
import pytest

from cocotasks.io.detections import detections_to_results, read_detections
from cocotasks.io.errors import CocoTasksError
from cocotasks.io.image_lists import find_image_list_tasks, read_image_list, write_image_list
from cocotasks.io.objects import image_table, object_table
from cocotasks.io.task_files import find_task_files, read_task_columns, read_task_file, task_file_path, write_task_file
from cocotasks.io.votes import read_vote_columns, read_votes, votes_frame, votes_table, write_votes

from .fixtures import BAD_TASK_FILES, image, obj, task_data


def test_image_list_round_trip(tmp_path):
    path = tmp_path / "imgIds_task_3_train.txt"
    write_image_list(path, [5, 2, 9])
    assert path.read_text() == "5\n2\n9\n"
    assert read_image_list(path) == [5, 2, 9]
    assert find_image_list_tasks(tmp_path, "train") == [3]


@pytest.mark.parametrize("text, message", [("1\nx\n", "line 2: not an image id"), ("4\n4\n", "line 2: duplicate")])
def test_image_list_errors(tmp_path, text, message):
    path = tmp_path / "l.txt"
    path.write_text(text)
    with pytest.raises(CocoTasksError, match=message):
        read_image_list(path)


def test_task_file_round_trip_is_lossless(tmp_path):
    data = task_data([obj(7, 1, 62, 10.25, 5.5, 20.125, 1), obj(8, 1, 47, 50, 40, 10, 0)], [image(1)])
    data["annotations"][0]["extra_field"] = {"kept": [1, 2.5]}
    path = task_file_path(tmp_path, 1, "test")
    write_task_file(path, data)
    back = read_task_file(path)
    assert back == data
    write_task_file(tmp_path / "again.json", back)
    assert (tmp_path / "again.json").read_bytes() == path.read_bytes()
    assert find_task_files(tmp_path) == {(1, "test"): path}


def test_task_file_loads_in_pycocotools(tmp_path):
    from pycocotools.coco import COCO

    path = task_file_path(tmp_path, 2, "train")
    write_task_file(path, task_data([obj(7, 1, 62, 10, 5, 20, 1), obj(8, 1, 47, 50, 40, 10, 0)], [image(1)]))
    coco = COCO(str(path))
    assert coco.getAnnIds(catIds=[1]) == [7]


@pytest.mark.parametrize("mutate, message", BAD_TASK_FILES)
def test_validation_errors_name_file_and_field(tmp_path, mutate, message):
    data = task_data([obj(7, 1, 62, 10, 5, 20, 1), obj(8, 1, 47, 50, 40, 10, 0)], [image(1)])
    mutate(data)
    path = tmp_path / "t.json"
    path.write_bytes(orjson.dumps(data))
    with pytest.raises(CocoTasksError, match=r"t\.json: " + message):
        read_task_columns(path)


def test_object_table_joins_tasks():
    t1 = task_data([obj(7, 1, 62, 10, 5, 20, 1), obj(8, 1, 47, 50, 40, 10, 0)], [image(1)])
    t2 = task_data([obj(7, 1, 62, 10, 5, 20, 0), obj(8, 1, 47, 50, 40, 10, 1), obj(9, 2, 62, 0, 0, 5, 0)],
                   [image(1), image(2)])
    table = object_table({1: t1, 2: t2})
    assert list(table["ann_id"]) == [7, 8, 9]
    assert list(table["task_1"].astype(object).where(table["task_1"].notna(), None)) == [1, 0, None]
    assert list(table["task_2"]) == [0, 1, 0]
    assert list(table["w"]) == [20, 10, 5]
    images = image_table({1: t1, 2: t2})
    assert list(images["task_1"]) == [True, False] and list(images["task_2"]) == [True, True]


def test_votes_round_trip_and_frame(tmp_path):
    path = tmp_path / "votes.json"
    path.write_bytes(orjson.dumps({"1": {"10": {"ann_a": {"7": 1, "8": 0}, "ann_b": {"7": 1, "8": 1}}}}))
    votes = read_votes(path)
    assert votes == {1: {10: {"ann_a": {7: 1, 8: 0}, "ann_b": {7: 1, 8: 1}}}}
    write_votes(tmp_path / "again.json", votes)
    assert read_votes(tmp_path / "again.json") == votes
    frame = votes_frame(votes)
    assert len(frame) == 4 and frame["vote"].sum() == 3


def test_votes_frame_read_in_one_pass(tmp_path):
    path = tmp_path / "votes.json"
    path.write_bytes(orjson.dumps({"3": {"10": {"b": {"7": 0, "8": 1}}, "11": {"a": {"9": True}, "b": {"9": 0}}}}))
    frame = votes_table([read_vote_columns(path)])
    assert frame.to_dict("list") == {"task": [3, 3, 3, 3], "image_id": [10, 10, 11, 11],
                                     "annotator": ["b", "b", "a", "b"], "ann_id": [7, 8, 9, 9], "vote": [0, 1, 1, 0]}
    assert list(frame["annotator"].cat.categories) == ["b", "a"]


@pytest.mark.parametrize("doc, message", [
    ({"1": {"10": {"a": {"7": 1, "8": 0.0}}}}, r"1\.10\.a\.8: vote must be 0 or 1, got 0\.0"),
    ({"1": {"10": {"a": {"7": 1}, "b": {"7": 1, "x8": 1}}}}, r"1\.10\.b\.x8: expected an integer id"),
    ({"1": {"10": {"a": {"7": "1"}}}}, r"1\.10\.a\.7: vote must be 0 or 1, got '1'"),
    ({"1": {"10": {"a": [1]}}}, r"1\.10\.a: expected \{ann_id: 0\|1\}"),
])
def test_votes_frame_errors_name_the_vote(tmp_path, doc, message):
    path = tmp_path / "votes.json"
    path.write_bytes(orjson.dumps(doc))
    with pytest.raises(CocoTasksError, match=message):
        read_vote_columns(path)


def test_votes_errors(tmp_path):
    path = tmp_path / "votes.json"
    path.write_bytes(orjson.dumps({"1": {"10": {"a": {"7": 2}}}}))
    with pytest.raises(CocoTasksError, match=r"votes\.json: 1\.10\.a\.7: vote must be 0 or 1"):
        read_votes(path)
    path.write_bytes(orjson.dumps({"x": {}}))
    with pytest.raises(CocoTasksError, match="expected an integer id"):
        read_votes(path)


def test_detections(tmp_path):
    path = tmp_path / "dets.json"
    dets = [{"image_id": 1, "category_id": 62, "bbox": [1.0, 2.0, 3.0, 4.0], "score": 0.5}]
    path.write_bytes(orjson.dumps(dets))
    frame = read_detections(path)
    assert list(frame["det_id"]) == [0] and frame["score"].iloc[0] == 0.5
    assert detections_to_results(frame) == dets
    path.write_bytes(orjson.dumps([{"image_id": 1, "category_id": 62, "bbox": [1, 2, 3], "score": 0.5}]))
    with pytest.raises(CocoTasksError, match=r"\[0\]\.bbox: Expected `array` of length 4"):
        read_detections(path)
    path.write_bytes(b"")
    with pytest.raises(CocoTasksError, match="file is empty"):
        read_detections(path)


def test_atomic_writes_use_the_usual_file_mode(tmp_path):
    import os

    from cocotasks.io.atomic import write_text_atomic

    old = os.umask(0o022)
    try:
        write_text_atomic(tmp_path / "a.txt", "x")
    finally:
        os.umask(old)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o644
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]
