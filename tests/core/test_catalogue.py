import orjson
import pytest

from cocotasks.catalogue import load_catalogue
from cocotasks.categories import category_by_id, category_id_by_name, coco_categories
from cocotasks.cli import main
from cocotasks.io.errors import CocoTasksError
from cocotasks.supercategories import derive_catalogue, supercategory_shares


def test_builtin_catalogue_has_the_14_tasks():
    cat = load_catalogue()
    assert cat.numbers == list(range(1, 15))
    assert cat[10].name == "serve wine" and "kitchen" in cat[10].supercategories
    assert category_id_by_name()["wine glass"] in cat[10].useful_category_ids
    assert category_id_by_name()["person"] not in cat[1].useful_category_ids


def test_category_table():
    cats = coco_categories()
    assert len(cats) == 80 and cats[0] == {"id": 1, "name": "person", "supercategory": "person"}
    assert category_by_id()[90]["name"] == "toothbrush"


def test_custom_catalogue_and_errors(tmp_path):
    path = tmp_path / "cat.json"
    task = {"number": 3, "name": "x", "prompt": "p", "supercategories": ["sports"]}
    path.write_bytes(orjson.dumps({"tasks": [task]}))
    cat = load_catalogue(path)
    assert cat.numbers == [3]
    with pytest.raises(CocoTasksError, match=r"unknown task number\(s\) \[4\]"):
        cat.select([4])
    path.write_bytes(orjson.dumps({"tasks": [{"number": 3, "name": "x", "prompt": "p", "supercategories": ["tools"]}]}))
    with pytest.raises(CocoTasksError, match=r"cat\.json: tasks\[0\]\.supercategories: unknown COCO supercategories"):
        load_catalogue(path)
    path.write_bytes(orjson.dumps({"tasks": [{"number": 3, "name": "x", "prompt": "p"}]}))
    with pytest.raises(CocoTasksError, match=r"tasks\[0\]\.supercategories: missing field"):
        load_catalogue(path)


def test_share_threshold_rule():
    import pandas as pd

    # task 1: 3 furniture (chair 62), 1 sports (skis 35) -> shares 0.75 / 0.25
    preferred = pd.DataFrame({"task": [1, 1, 1, 1], "coco_category_id": [62, 62, 62, 35]})
    shares = supercategory_shares(preferred)
    assert list(shares["supercategory"]) == ["furniture", "sports"]
    assert list(shares["share"]) == [0.75, 0.25]
    assert derive_catalogue(load_catalogue(), preferred, 0.3)[1].supercategories == ("furniture",)
    assert derive_catalogue(load_catalogue(), preferred, 0.2)[1].supercategories == ("furniture", "sports")
    assert derive_catalogue(load_catalogue(), preferred, 0.2)[2] == load_catalogue()[2]


def test_shipped_supercategories_are_derived_from_the_release(shared_data, tmp_path):
    out = tmp_path / "cat.json"
    main(["catalogue", "derive", "--annotations", str(shared_data / "coco-tasks" / "test_preferred"),
          "--out", str(out)])
    assert load_catalogue(out).to_json() == load_catalogue().to_json()


def test_derive_says_which_tasks_kept_their_supercategories(tmp_path, capsys):
    from cocotasks.io.task_files import task_file_path, write_task_file

    from .fixtures import image, obj, task_data

    write_task_file(task_file_path(tmp_path / "ann", 1, "test"), task_data([obj(1, 1, 62, 0, 0, 5, 1)], [image(1)]))
    write_task_file(task_file_path(tmp_path / "ann", 2, "test"), task_data([obj(2, 1, 62, 0, 0, 5, 0)], [image(1)]))
    main(["catalogue", "derive", "--annotations", str(tmp_path / "ann"), "--out", str(tmp_path / "cat.json")])
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].endswith("-> furniture   (furniture 100.0%)")
    builtin = ", ".join(load_catalogue()[2].supercategories)
    assert lines[1].endswith(f"-> {builtin}   (no chosen object: kept from the base catalogue)")
