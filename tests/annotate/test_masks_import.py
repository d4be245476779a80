"""Masks for display, and importing a campaign all or nothing."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from pycocotools import mask as mask_utils
from sqlalchemy import text

from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.importer import import_campaign
from cocotasks.io.errors import CocoTasksError
from cocotasks.overlays import MaskError, display_polygons
from tests.annotate.conftest import import_world


def test_polygons_are_checked_and_kept():
    assert display_polygons([[1, 2, 3, 4, 5, 6.04]], 10, 10) == [[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]]
    for bad in ([], [[1, 2, 3, 4]], [[1, 2, 3, 4, 5]], [[1, 2, 3, 4, 5, "x"]], [[1, 2, 3, 4, 5, float("nan")]], 7):
        with pytest.raises(MaskError):
            display_polygons(bad, 10, 10)


def test_rle_becomes_the_outline_of_its_mask():
    mask = np.zeros((20, 30), dtype=np.uint8)
    mask[5:10, 3:12] = 1
    compressed = mask_utils.encode(np.asfortranarray(mask))
    polygons = display_polygons({"size": [20, 30], "counts": compressed["counts"].decode()}, 20, 30)
    assert polygons == [[3.5, 5.5, 3.5, 9.5, 11.5, 9.5, 11.5, 5.5]]
    flat = mask.flatten(order="F")
    change = np.flatnonzero(np.diff(flat)) + 1
    counts = np.diff(np.concatenate([[0], change, [flat.size]])).tolist()
    assert display_polygons({"size": [20, 30], "counts": counts}, 20, 30) == polygons


@pytest.mark.parametrize(
    "rle",
    [
        {"size": [20, 30], "counts": "not rle at all"},
        {"size": [21, 30], "counts": [600]},
        {"size": [20, 30], "counts": [10, 20]},
        {"size": [20, 30], "counts": [600]},
        {"size": "20x30", "counts": [600]},
    ],
)
def test_broken_rle_is_an_error(rle):
    with pytest.raises(MaskError):
        display_polygons(rle, 20, 30)


def test_import_counts_and_crowd_flags(store):
    with store.engine.connect() as conn:
        assert conn.execute(text("SELECT COUNT(*) FROM items")).scalar() == 12
        assert conn.execute(text("SELECT COUNT(*) FROM objects WHERE iscrowd = 1")).scalar() == 6
        splits = dict(conn.execute(text("SELECT split, COUNT(*) FROM items GROUP BY split")).all())
    assert splits == {"train": 8, "test": 4}


def test_reimport_adds_nothing(store, world):
    again = import_campaign(store.engine, [world / "instances.json"], world / "lists", world / "images", progress=False)
    assert again == {"tasks": 0, "images": 0, "objects": 0, "items": 0}


def _broken_world(world, tmp_path):
    copy = tmp_path / "broken"
    shutil.copytree(world, copy)
    return copy


def _count(store: Campaign, table: str) -> int:
    with store.engine.connect() as conn:
        return conn.execute(text(f"SELECT COUNT(*) FROM {table}")).scalar()


@pytest.fixture
def empty(tmp_path) -> Campaign:
    store = Campaign.create(str(tmp_path / "empty.db"))
    yield store
    store.close()


def test_missing_image_file_is_an_error_with_nothing_imported(empty, world, tmp_path):
    broken = _broken_world(world, tmp_path)
    (broken / "images" / "000000000104.jpg").unlink()
    with pytest.raises(CocoTasksError, match=r"000000000104\.jpg: image file not found"):
        import_world(empty, broken)
    assert all(_count(empty, t) == 0 for t in ("images", "objects", "items", "tasks"))


def test_broken_mask_is_an_error_with_nothing_imported(empty, world, tmp_path):
    broken = _broken_world(world, tmp_path)
    data = json.loads((broken / "instances.json").read_text())
    data["annotations"][7]["segmentation"] = {"size": [120, 160], "counts": "garbage!"}
    (broken / "instances.json").write_text(json.dumps(data))
    with pytest.raises(CocoTasksError, match=r"annotations\[7\]\.segmentation: broken mask of annotation 1007"):
        import_world(empty, broken)
    assert all(_count(empty, t) == 0 for t in ("images", "objects", "items"))


def test_image_size_mismatch_and_unknown_list_ids_are_errors(empty, world, tmp_path):
    broken = _broken_world(world, tmp_path)
    data = json.loads((broken / "instances.json").read_text())
    data["images"][0]["width"] = 999
    (broken / "instances.json").write_text(json.dumps(data))
    with pytest.raises(CocoTasksError, match="but .* says 999×120"):
        import_world(empty, broken)
    shutil.copy(world / "instances.json", broken / "instances.json")
    with (broken / "lists" / "imgIds_task_1_train.txt").open("a") as f:
        f.write("555\n")
    with pytest.raises(CocoTasksError, match="image 555 is in no instances file"):
        import_world(empty, broken)
    assert _count(empty, "items") == 0


def test_a_task_outside_the_catalogue_is_an_error(empty, world, tmp_path):
    broken = _broken_world(world, tmp_path)
    (broken / "lists" / "imgIds_task_99_train.txt").write_text("101\n")
    with pytest.raises(CocoTasksError, match="unknown task number"):
        import_world(empty, broken)


def test_commands_need_an_initialised_database(tmp_path):
    with pytest.raises(CocoTasksError, match="not initialised"):
        Campaign.open(str(tmp_path / "nothing.db"))


@pytest.mark.parametrize(
    ("section", "index", "field", "value", "message"),
    [
        ("annotations", 2, "category_id", "abc", r"annotations\[2\]\.category_id: Expected `int`, got `str`"),
        ("annotations", 2, "category_id", 999, r"annotations\[2\]\.category_id: 999 is not a COCO category id"),
        ("annotations", 3, "id", "1003", r"annotations\[3\]\.id: Expected `int`, got `str`"),
        ("annotations", 4, "bbox", [1, 2, "3", 4], r"annotations\[4\]\.bbox\[2\]: Expected `float`, got `str`"),
        ("annotations", 4, "bbox", [1, 2, -3, 4], r"annotations\[4\]\.bbox: expected 4 non-negative numbers"),
        ("annotations", 0, "iscrowd", "no", r"annotations\[0\]\.iscrowd: Expected `int`, got `str`"),
        ("annotations", 0, "iscrowd", 2, r"annotations\[0\]\.iscrowd: expected 0 or 1, got 2"),
        ("images", 1, "file_name", "/etc/passwd", r"images\[1\]\.file_name: '/etc/passwd' lies outside the image"),
        ("images", 1, "file_name", "../world/images/000000000102.jpg", r"images\[1\]\.file_name: .* lies outside"),
        ("images", 0, "width", "160", r"images\[0\]\.width: Expected `float`, got `str`"),
        ("annotations", 1, "id", -5, r"annotations\[1\]\.id: expected a non-negative integer, got -5"),
    ],
)
def test_a_bad_field_is_one_line_naming_file_and_field_with_nothing_written(
    empty, world, tmp_path, section, index, field, value, message
):
    broken = _broken_world(world, tmp_path)
    data = json.loads((broken / "instances.json").read_text())
    data[section][index][field] = value
    (broken / "instances.json").write_text(json.dumps(data))
    with pytest.raises(CocoTasksError, match=r"instances\.json: " + message) as error:
        import_world(empty, broken)
    assert "\n" not in str(error.value)
    assert all(_count(empty, t) == 0 for t in ("images", "objects", "items", "tasks"))
