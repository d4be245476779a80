"""Every format's one check: each rule refuses a hand-made bad file with one line naming file, row and field."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import orjson
import pytest

from cocotasks.cli import main
from cocotasks.io import positives_only, task_files
from cocotasks.io.detections import parse_detections, read_detections
from cocotasks.io.errors import CocoTasksError
from cocotasks.io.feature_file import FeatureCache, FeatureTag, write_feature_file
from cocotasks.io.image_lists import read_image_list
from cocotasks.io.instances import load_instances
from cocotasks.io.positives_only import check_positives_only, read_positives_only
from cocotasks.io.task_files import read_task_columns, read_task_file, write_task_file

from .fixtures import image, obj, task_data

ROOT = Path(__file__).resolve().parents[2]


def _task_file() -> dict:
    """Objects 7, 8 on image 1 (100 x 80) and 9 on image 2 (60 x 50)."""
    return task_data([obj(7, 1, 62, 10, 5, 20, 1), obj(8, 1, 47, 50, 40, 10, 0), obj(9, 2, 1, 0, 0, 5, 0)],
                     [image(1), image(2, 60, 50)])


def _written(path: Path, data: object) -> Path:
    path.write_bytes(orjson.dumps(data))
    return path


def _error_of(read, path: Path, data: object) -> str:
    """The one-line error ``read`` raises on ``data`` written to ``path``."""
    with pytest.raises(CocoTasksError) as raised:
        read(_written(path, data))
    return str(raised.value)


def _set(section: str, index: int, field: str, value: object):
    def change(doc: dict) -> None:
        if value is DROP:
            del doc[section][index][field]
        else:
            doc[section][index][field] = value
    return change


DROP = object()
A, IMG = "annotations", "images"
# (change, the error after "t.json: ") for every rule of the task-file format
BAD_TASK = [
    *[(_set(A, 2, key, DROP), f"annotations[2].{key}: missing field") for key in
      ("id", "image_id", "bbox", "segmentation", "area", "iscrowd", "COCO_category_id", "category_id")],
    *[(_set(IMG, 1, key, DROP), f"images[1].{key}: missing field") for key in ("id", "width", "height")],
    (lambda d: d.pop("categories"), "categories: missing field"),
    (lambda d: d.update(annotations={}), "annotations: Expected `array`, got `object`"),
    (lambda d: d["annotations"].__setitem__(1, [8, 1]), "annotations[1]: Expected `object`, got `array`"),
    (_set(A, 1, "id", "8"), "annotations[1].id: Expected `int`, got `str`"),
    (_set(A, 2, "id", True), "annotations[2].id: Expected `int`, got `bool`"),
    (_set(A, 2, "id", 9.0), "annotations[2].id: Expected `int`, got `float`"),
    (_set(A, 0, "id", 2**63), "annotations[0].id: Expected `int` <= 9223372036854775807"),
    (_set(A, 2, "id", 7), "annotations[2].id: duplicate annotation id 7"),
    (_set(A, 1, "category_id", 2), "annotations[1].category_id: Invalid enum value 2"),
    (_set(A, 1, "category_id", True), "annotations[1].category_id: Expected `int`, got `bool`"),
    (_set(A, 0, "image_id", 3), "annotations[0].image_id: image 3 is not in images"),
    (_set(A, 0, "image_id", None), "annotations[0].image_id: Expected `int`, got `null`"),
    (_set(A, 2, "bbox", "0 0 5 5"), "annotations[2].bbox: Expected `array`, got `str`"),
    (_set(A, 2, "bbox", [0, 0, 5]), "annotations[2].bbox: Expected `array` of length 4"),
    (_set(A, 2, "bbox", [0, 0, "5", 5]), "annotations[2].bbox[2]: Expected `float`, got `str`"),
    (_set(A, 0, "bbox", [10, 5, -1, 20]), "annotations[0].bbox: box [10, 5, -1, 20] lies outside the 100x80 image"),
    (_set(A, 0, "bbox", [-1.5, 5, 20, 20]), "annotations[0].bbox: box [-1.5, 5, 20, 20] lies outside the 100x80 image"),
    (_set(A, 0, "bbox", [81.5, 5, 20, 20]), "annotations[0].bbox: box [81.5, 5, 20, 20] lies outside the 100x80 image"),
    (_set(A, 2, "bbox", [0, 40, 5, 11.5]), "annotations[2].bbox: box [0, 40, 5, 11.5] lies outside the 60x50 image"),
    (_set(IMG, 1, "id", 1), "images[1].id: duplicate image id 1"),
    (_set(IMG, 0, "width", "100"), "images[0].width: Expected `float`, got `str`"),
]


@pytest.mark.parametrize("change, message", BAD_TASK)
def test_every_task_file_rule_names_file_row_and_field(tmp_path, change, message):
    data = _task_file()
    change(data)
    for read in (read_task_columns, read_task_file):
        assert _error_of(read, tmp_path / "t.json", data) == f"{tmp_path / 't.json'}: {message}"


def test_the_first_bad_row_is_named(tmp_path):
    data = _task_file()
    for i in (2, 1):  # two boxes outside their image: the earlier one is the error
        data["annotations"][i]["bbox"] = [0, 0, 500, 5]
    path = tmp_path / "t.json"
    path.write_bytes(orjson.dumps(data))
    with pytest.raises(CocoTasksError, match=r"annotations\[1\]\.bbox: box \[0, 0, 500, 5\]"):
        read_task_columns(path)
    data = _task_file()
    data["annotations"] += [obj(9, 1, 1, 0, 0, 5, 0), obj(7, 1, 1, 0, 0, 5, 0)]  # rows 3 and 4 repeat ids
    with pytest.raises(CocoTasksError, match=r"annotations\[3\]\.id: duplicate annotation id 9"):
        read_task_columns(_written(tmp_path / "t.json", data))


@pytest.mark.parametrize("field, value", [
    ("bbox", [-1, -1, 20, 20]), ("bbox", [81, 61, 20, 20]), ("bbox", [10.5, 5.25, 0, 0]), ("extra", {"kept": True}),
])
def test_edge_cases_pass(tmp_path, field, value):
    data = _task_file()
    data["annotations"][0][field] = value  # one pixel of tolerance; a box of no size; unread fields
    path = tmp_path / "t.json"
    write_task_file(path, data)
    assert read_task_file(path) == data
    columns = read_task_columns(path)
    assert (columns.ann_id.tolist(), columns.image_id.tolist(), columns.label.tolist()) == ([7, 8, 9], [1, 1, 2],
                                                                                            [1, 0, 0])
    assert (columns.coco_category_id.tolist(), columns.image_ids.tolist()) == ([62, 47, 1], [1, 2])


def test_task_file_against_its_image_list(tmp_path):
    path = tmp_path / "t.json"
    write_task_file(path, _task_file())
    assert read_task_columns(path, [2, 1, 5]).image_ids.tolist() == [1, 2]
    with pytest.raises(CocoTasksError, match=r"t\.json: images\[1\]\.id: image 2 is absent from the task's image list"):
        read_task_columns(path, [1])


@pytest.mark.parametrize("text, message", [(b"", "file is empty"), (b" \n", "file is empty"),
                                           (b"{", "not valid JSON"), (b"[]", "Expected `object`, got `array`")])
def test_unreadable_task_files(tmp_path, text, message):
    path = tmp_path / "t.json"
    path.write_bytes(text)
    with pytest.raises(CocoTasksError, match=f"^{path}: {message}"):
        read_task_columns(path)
    with pytest.raises(CocoTasksError, match="file not found"):
        read_task_columns(tmp_path / "absent.json")


def _instances() -> dict:
    return {"images": [image(1), image(2)], "annotations": [obj(7, 1, 62, 10, 5, 20), obj(8, 2, 47, 1, 1, 5)]}


@pytest.mark.parametrize("change, message", [
    (lambda d: d.update(images=[], annotations=[]), "images: no images"),
    (_set(IMG, 1, "file_name", DROP), "images[1].file_name: missing field"),
    (_set(IMG, 1, "id", 1), "images[1].id: duplicate image id 1"),
    (_set(A, 1, "id", 7), "annotations[1].id: duplicate annotation id 7"),
    (_set(A, 1, "image_id", 5), "annotations[1].image_id: image 5 is not in images"),
    (_set(A, 1, "iscrowd", 3), "annotations[1].iscrowd: expected 0 or 1, got 3"),
    (_set(A, 0, "bbox", [1, 2]), "annotations[0].bbox: Expected `array` of length 4"),
])
def test_every_instances_rule_names_file_row_and_field(tmp_path, change, message):
    data = _instances()
    change(data)
    assert _error_of(load_instances, tmp_path / "i.json", data) == f"{tmp_path / 'i.json'}: {message}"


def test_good_instances_load_as_they_are(tmp_path):
    path = tmp_path / "i.json"
    path.write_bytes(orjson.dumps(_instances()))
    assert load_instances(path) == _instances()


DETECTIONS = [{"image_id": 1, "category_id": 62, "bbox": [1, 2, 3, 4], "score": 0.5},
              {"image_id": 2, "category_id": 47, "bbox": [0, 0, 1.5, 1], "score": 1, "segmentation": [[1, 2]]}]


@pytest.mark.parametrize("index, field, value, message", [
    (1, "score", 1.5, "[1].score: expected a number in [0, 1], got 1.5"),
    (0, "score", -0.25, "[0].score: expected a number in [0, 1], got -0.25"),
    (1, "score", "high", "[1].score: Expected `float`, got `str`"),
    (1, "bbox", [1, 2, 3], "[1].bbox: Expected `array` of length 4, got 3"),
    (0, "image_id", DROP, "[0].image_id: missing field"),
    (1, "category_id", 4.5, "[1].category_id: Expected `int`, got `float`"),
])
def test_every_detections_rule_names_file_row_and_field(index, field, value, message):
    dets = [dict(d) for d in DETECTIONS]
    _set("d", index, field, value)({"d": dets})
    with pytest.raises(CocoTasksError) as raised:
        parse_detections(dets, "d.json")
    assert str(raised.value) == f"d.json: {message}"


def test_detections_frame(tmp_path):
    path = tmp_path / "d.json"
    path.write_bytes(orjson.dumps(DETECTIONS))
    frame = read_detections(path)
    assert frame.to_dict("list") == {"det_id": [0, 1], "image_id": [1, 2], "category_id": [62, 47],
                                     "x": [1.0, 0.0], "y": [2.0, 0.0], "w": [3.0, 1.5], "h": [4.0, 1.0],
                                     "score": [0.5, 1.0]}
    with pytest.raises(CocoTasksError, match=r"d\.json: expected a list of detections"):
        parse_detections({"image_id": 1}, "d.json")


def _positives() -> dict:
    ann = {"image_id": 1, "bbox": [1, 2, 3, 4], "segmentation": [[1, 2, 3, 4, 5, 6]], "COCO_category_id": 62,
           "category_id": 1, "id": 0}
    return {"images": [{"id": 1}], "annotations": [ann, {**ann, "id": 1}]}


@pytest.mark.parametrize("change, message", [
    (_set(A, 1, "category_id", 0), "annotations[1].category_id: expected task index 1 for task 2, got 0"),
    (_set(A, 1, "segmentation", DROP), "annotations[1].segmentation: missing field"),
    (_set(A, 0, "COCO_category_id", "chair"), "annotations[0].COCO_category_id: Expected `int`, got `str`"),
    (_set(IMG, 0, "id", DROP), "images[0].id: missing field"),
])
def test_every_positives_only_rule_names_file_row_and_field(tmp_path, change, message):
    data = _positives()
    change(data)
    path = tmp_path / "coco_task_test2.json"
    for read in (read_positives_only, check_positives_only):
        assert _error_of(lambda p, read=read: read(p, 2), path, data) == f"{path}: {message}"


def test_image_list_names_the_line(tmp_path):
    path = tmp_path / "imgIds_task_1_test.txt"
    path.write_text("5\n\n7\n5\n")
    with pytest.raises(CocoTasksError) as raised:
        read_image_list(path)
    assert str(raised.value) == f"{path}: line 4: duplicate image id 5"


def _features(path: Path, **groups) -> None:
    tag = FeatureTag("resnet101", "IMAGENET1K_V2", "ab" * 32, 224, 3)
    write_feature_file(path, tag, np.array([7, 8]), np.array([1, 1]), np.ones((2, 3)), **groups)


def test_feature_file_checks_name_the_dataset(tmp_path):
    path = tmp_path / "f.h5"
    _features(path)
    cache = FeatureCache(path)
    assert cache.object_rows(np.array([8, 7]), "t.json").tolist() == [1, 0]
    missing = r"f\.h5: objects/ids: 1 objects of t\.json have no vector \(e\.g\. id 9\)"
    with pytest.raises(CocoTasksError, match=missing):
        cache.object_rows(np.array([7, 9]), "t.json")
    import h5py

    with h5py.File(path, "a") as handle:
        del handle["objects/features"]
    with pytest.raises(CocoTasksError, match=r"f\.h5: objects/features: missing dataset"):
        FeatureCache(path)


def test_cli_validates_every_format(tmp_path, capsys):
    folder = tmp_path / "annotations"
    write_task_file(folder / "task_1_test.json", _task_file())
    (tmp_path / "i.json").write_bytes(orjson.dumps(_instances()))
    (tmp_path / "d.json").write_bytes(orjson.dumps(DETECTIONS))
    (tmp_path / "pos").mkdir()
    (tmp_path / "pos" / "coco_task_test2.json").write_bytes(orjson.dumps(_positives()))
    _features(tmp_path / "f.h5")
    args = ["validate", "--annotations", str(folder), "--instances", str(tmp_path / "i.json"), "--detections",
            str(tmp_path / "d.json"), "--positives", str(tmp_path / "pos"), "--features", str(tmp_path / "f.h5")]
    main(args)
    out = capsys.readouterr().out
    assert "1 task files OK" in out and "2 images, 2 objects OK" in out and "2 detections OK" in out
    assert "1 positives-only files OK" in out and "f.h5: resnet101" in out
    bad = _task_file()
    bad["annotations"][1]["bbox"] = [99, 0, 5, 5]
    write_task_file(folder / "task_1_test.json", bad)
    with pytest.raises(SystemExit, match="2"):
        main(["validate", "--annotations", str(folder)])
    err = capsys.readouterr().err
    assert err == f"error: {folder / 'task_1_test.json'}: annotations[1].bbox: box [99, 0, 5, 5] lies outside " \
                  "the 100x80 image\n"


def test_cli_reads_and_decodes_each_file_once(tmp_path, capsys, monkeypatch, json_reads):
    """`validate` checks a task file and a positives-only file with one read and one typed decode each, and
    builds no plain dict of either (nobody uses it)."""
    folder = tmp_path / "annotations"
    write_task_file(folder / "task_1_test.json", _task_file())
    (tmp_path / "pos").mkdir()
    (tmp_path / "pos" / "coco_task_test2.json").write_bytes(orjson.dumps(_positives()))
    parses: Counter[tuple[str, str]] = Counter()

    def counting(name, real):
        def counted(*args):  # the file's path is the last argument of both
            parses[(name, Path(args[-1]).name)] += 1
            return real(*args)
        return counted

    for module in (task_files, positives_only):
        for name in ("decode_checked", "parse_json"):
            monkeypatch.setattr(module, name, counting(name, getattr(module, name)))
    main(["validate", "--annotations", str(folder), "--positives", str(tmp_path / "pos")])
    assert "1 positives-only files OK" in capsys.readouterr().out
    assert parses == Counter([("decode_checked", "task_1_test.json"), ("decode_checked", "coco_task_test2.json")])
    assert json_reads == Counter([folder / "task_1_test.json", tmp_path / "pos" / "coco_task_test2.json"])


def test_a_task_file_without_images_is_refused(tmp_path, capsys):
    folder = tmp_path / "annotations"
    write_task_file(folder / "task_1_test.json", _task_file())
    write_task_file(folder / "task_8_test.json", task_data([], []))
    with pytest.raises(SystemExit, match="2"):
        main(["validate", "--annotations", str(folder)])
    assert capsys.readouterr().err == (f"error: {folder / 'task_8_test.json'}: images: task 8 has no images "
                                       "(remove the file; stats and training refuse it)\n")
