import graphlib

import orjson
import pytest
from pycocotools.coco import COCO

from cocotasks.cli import main
from cocotasks.convert import convert_positives_only
from cocotasks.io.errors import CocoTasksError
from cocotasks.io.jsonio import load_json
from cocotasks.io.positives_only import find_positives_only_files, positives_only_data, read_positives_only
from cocotasks.io.task_files import read_task_file

from .fixtures import image, obj


def instances():
    return {"images": [image(1), image(2)],
            "annotations": [obj(11, 1, 62, 10, 10, 20), obj(12, 1, 62, 50, 40, 20), obj(13, 2, 44, 0, 0, 5),
                            obj(14, 2, 1, 30, 30, 30, crowd=1)],
            "categories": [{"id": 62, "name": "chair"}]}


def positives(task=1):
    pref = obj(0, 1, 62, 50, 40, 20)
    pref["COCO_category_id"], pref["category_id"] = 62, task - 1
    return {"images": [image(1), image(2), image(3)], "annotations": [pref], "categories": []}


def test_marks_the_matching_object_and_keeps_every_other_object():
    data, report = convert_positives_only(positives(), instances(), 1, "test", "p.json")
    labels = {a["id"]: (a["category_id"], a["COCO_category_id"]) for a in data["annotations"]}
    assert labels == {11: (0, 62), 12: (1, 62), 13: (0, 44), 14: (0, 1)}
    assert (report.images, report.skipped_images, report.preferred) == (2, 1, 1)


def test_unmatched_preferred_object_is_an_error():
    pos = positives()
    pos["annotations"][0]["bbox"] = [51, 40, 20, 20]
    with pytest.raises(CocoTasksError, match=r"p\.json: annotations\[0\]: no COCO object of image 1"):
        convert_positives_only(pos, instances(), 1, "test", "p.json")


def test_wrong_task_index_is_an_error(tmp_path):
    path = tmp_path / "coco_task_test2.json"
    path.write_bytes(orjson.dumps(positives(task=1)))
    assert find_positives_only_files(tmp_path) == {(2, "test"): path}
    with pytest.raises(CocoTasksError, match=r"annotations\[0\]\.category_id: expected task index 1"):
        read_positives_only(path, 2)


def test_real_released_test_split_on_coco128(shared_data, tmp_path):
    pos_dir = shared_data / "coco-tasks" / "test_preferred"
    inst_path = shared_data / "coco128" / "annotations" / "instances_train2017.json"
    main(["convert", "--positives", str(pos_dir), "--instances", str(inst_path), "--out", str(tmp_path)])
    # none of the test images of tasks 8..14 is a COCO128 image: no (empty) file is written for them
    assert sorted(p.name for p in tmp_path.glob("task_*.json")) == sorted(f"task_{t}_test.json" for t in range(1, 8))
    main(["validate", "--annotations", str(tmp_path)])
    inst = load_json(inst_path)
    by_image = {}
    for a in inst["annotations"]:
        by_image.setdefault(a["image_id"], []).append(a)
    images_total = positives_with_objects = 0
    for t in range(1, 8):
        released = load_json(pos_dir / f"coco_task_test{t}.json")
        ours = read_task_file(tmp_path / f"task_{t}_test.json")
        coco = COCO(str(tmp_path / f"task_{t}_test.json"))
        kept = {img["id"] for img in ours["images"]}
        images_total += len(kept)
        expected = {(a["image_id"], tuple(a["bbox"])) for a in released["annotations"] if a["image_id"] in kept}
        chosen = {(a["image_id"], tuple(a["bbox"])) for a in ours["annotations"] if a["category_id"] == 1}
        assert chosen == expected
        assert len(coco.getAnnIds(catIds=[1])) == len(expected)
        positives_with_objects += len({i for i, _ in expected})
        noncrowd = sum(1 for i in kept for a in by_image.get(i, []) if not a["iscrowd"])
        zeros = sum(1 for a in ours["annotations"] if a["category_id"] == 0 and not a["iscrowd"])
        assert zeros == noncrowd - len(expected)
    assert images_total == 85 and positives_with_objects == 26


def test_positives_only_keeps_the_input_order_of_preferred_objects(tmp_path):
    released = {"images": [image(2), image(1)],
                "annotations": [{**obj(30, 1, 62, 0, 0, 5), "COCO_category_id": 62, "category_id": 1},
                                {**obj(12, 2, 44, 0, 0, 5), "COCO_category_id": 44, "category_id": 0},
                                {**obj(7, 2, 44, 9, 9, 5), "COCO_category_id": 44, "category_id": 1}]}
    data = positives_only_data(released, task=4)
    assert [(a["id"], a["image_id"], a["COCO_category_id"], a["category_id"]) for a in data["annotations"]] == [
        (0, 1, 62, 3), (1, 2, 44, 3)]  # the task file's order (not COCO id order: 30 before 7)
    assert [img["id"] for img in data["images"]] == [2, 1] and data["licenses"] == ""
    assert [c["id"] for c in data["categories"]] == list(range(14)) and data["categories"][3]["name"].startswith("get")
    assert list(data["annotations"][0]) == ["segmentation", "area", "iscrowd", "image_id", "bbox",
                                            "COCO_category_id", "category_id", "id"]


def test_positives_only_of_real_coco128_ids_keeps_the_task_files_order(shared_data, tmp_path):
    main(["convert", "--positives", str(shared_data / "coco-tasks" / "test_preferred"), "--instances",
          str(shared_data / "coco128" / "annotations" / "instances_train2017.json"), "--out", str(tmp_path / "rel")])
    main(["convert", "--to", "positives-only", "--annotations", str(tmp_path / "rel"), "--out", str(tmp_path / "pos")])
    for task in (1, 2, 4):  # the tasks with several preferred objects on COCO128's images
        released = read_task_file(tmp_path / "rel" / f"task_{task}_test.json")["annotations"]
        ours = load_json(tmp_path / "pos" / f"coco_task_test{task}.json")["annotations"]
        preferred = [(a["image_id"], a["bbox"]) for a in released if a["category_id"] == 1]
        assert [(a["image_id"], a["bbox"]) for a in ours] == preferred and len(preferred) > 1
        assert [a["id"] for a in ours] == list(range(len(ours)))
    real_ids = [a["id"] for a in read_task_file(tmp_path / "rel" / "task_1_test.json")["annotations"]
                if a["category_id"] == 1]
    assert real_ids != sorted(real_ids)  # COCO128's real ids are not in file order: the order shown is not id order


def _instances_for(positives_dir, out):
    """COCO instances holding the preferred objects of the positives-only files and, per image, a
    non-preferred object of the same class 1 px beside one. An object preferred in several tasks is
    one COCO object; ids ascend in an order that keeps every file's object order (COCO id order)."""
    images, objects, follows = {}, {}, {}
    for path in positives_dir.glob("coco_task_test*.json"):
        data = load_json(path)
        images.update({img["id"]: img for img in data["images"]})
        previous = None
        for ann in data["annotations"]:
            coco = {k: v for k, v in ann.items() if k not in ("COCO_category_id", "category_id", "id")}
            key = orjson.dumps(coco)
            objects[key] = {**coco, "category_id": ann["COCO_category_id"]}
            follows.setdefault(key, set())
            if previous is not None:
                follows[key].add(previous)
            previous = key
    order = list(graphlib.TopologicalSorter(follows).static_order())
    annotations = [objects[key] for key in order]
    shifted = [{**a, "bbox": [a["bbox"][0] + 1, *a["bbox"][1:]],
                "segmentation": [[v + 1 if i % 2 == 0 else v for i, v in enumerate(p)] for p in a["segmentation"]]}
               for a in {a["image_id"]: a for a in annotations}.values()]
    everything = [{**a, "id": 100 + n} for n, a in enumerate(annotations + shifted)]
    out.write_bytes(orjson.dumps({"images": list(images.values()), "annotations": everything, "categories": []}))


@pytest.mark.slow
def test_positives_only_round_trip_on_the_real_files(shared_data, tmp_path):
    # the released test split's positives-only files -> released format -> positives-only: byte for byte
    original = shared_data / "coco-tasks" / "test_preferred"
    _instances_for(original, tmp_path / "instances.json")
    main(["convert", "--positives", str(original), "--instances", str(tmp_path / "instances.json"),
          "--out", str(tmp_path / "released")])
    main(["convert", "--to", "positives-only", "--annotations", str(tmp_path / "released"),
          "--out", str(tmp_path / "again")])
    for task in range(1, 15):  # the same images and objects; their order is the converted task file's
        name = f"coco_task_test{task}.json"
        ours, theirs = load_json(tmp_path / "again" / name), load_json(original / name)
        assert ours["images"] == theirs["images"] and ours["categories"] == theirs["categories"], name

        def objects(doc):
            return sorted(orjson.dumps({k: v for k, v in a.items() if k != "id"}) for a in doc["annotations"])

        assert objects(ours) == objects(theirs), name
    released = read_task_file(tmp_path / "released" / "task_3_test.json")
    assert sum(a["category_id"] for a in released["annotations"]) == 824  # every preferred object found


def test_convert_directions_refuse_the_other_direction_options(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["convert", "--to", "positives-only", "--out", str(tmp_path)])
    assert "--to positives-only takes --annotations" in capsys.readouterr().err
