"""Reading the sampling pool: fields kept, masks skipped, every layout parsed alike, clean errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cocotasks.io.errors import CocoTasksError
from cocotasks.sampling.pool import merge_pools, read_pool
from tests.sampling.instances_factory import BED, CHAIR, CUP, PERSON, instances_doc, pool_of, write_doc


def test_pool_counts_non_crowd_objects_per_image_and_class(tmp_path):
    doc = instances_doc({30: [CHAIR, CHAIR, (CUP, 1)], 10: [PERSON], 20: []})
    pool = read_pool(write_doc(tmp_path / "i.json", doc))
    assert pool.image_ids.tolist() == [10, 20, 30]
    pairs = sorted(zip(pool.image_ids[pool.pair_image].tolist(), pool.pair_category.tolist(), pool.pair_count.tolist(),
                       strict=True))
    assert pairs == [(10, PERSON, 1), (30, CHAIR, 2)]
    assert pool.crowd_objects == 1 and pool.objects == 3
    assert len(pool.sha256) == 64


@pytest.mark.parametrize("indent", [None, 2])
def test_reader_matches_a_full_parse_whatever_the_layout(tmp_path, indent):
    doc = instances_doc({1: [CHAIR, BED, (PERSON, 1)], 2: [CUP], 3: []})
    doc["annotations"][1]["segmentation"] = {"counts": "PPn0;5K3M", "size": [480, 640]}  # compressed RLE
    doc["annotations"][0]["segmentation"] = [[1, 2, 3, 4, 5, 6], [-1.5e2, 2, 3.0, 4, 5, 6]]
    doc["info"] = {"description": 'a string holding "segmentation": [[1, 2]] and [[3]]'}
    compact = tmp_path / "compact.json"
    compact.write_bytes(json.dumps(doc, separators=(",", ":")).encode())
    spaced = write_doc(tmp_path / "spaced.json", doc, indent=indent)
    expected = pool_of(doc, "x")
    for path in (compact, spaced):
        pool = read_pool(path)
        for field in ("image_ids", "pair_image", "pair_category", "pair_count"):
            assert np.array_equal(getattr(pool, field), getattr(expected, field))
        assert pool.crowd_objects == 1


def test_merge_pools_joins_disjoint_files_and_rejects_shared_ids(tmp_path):
    a = read_pool(write_doc(tmp_path / "a.json", instances_doc({5: [CHAIR], 1: [CUP, CUP]})))
    b = read_pool(write_doc(tmp_path / "b.json", instances_doc({3: [BED]})))
    merged = merge_pools([a, b])
    assert merged.image_ids.tolist() == [1, 3, 5]
    got = sorted(zip(merged.image_ids[merged.pair_image].tolist(), merged.pair_category.tolist(), strict=True))
    assert got == [(1, CUP), (3, BED), (5, CHAIR)]
    with pytest.raises(CocoTasksError, match="image id 1 is in more than one file"):
        merge_pools([a, a])


def test_without_drops_images_and_their_objects(tmp_path):
    pool = read_pool(write_doc(tmp_path / "a.json", instances_doc({1: [CHAIR], 2: [BED, BED], 3: [CUP]})))
    rest = pool.without(np.array([2, 99]))
    assert rest.image_ids.tolist() == [1, 3]
    assert sorted(rest.image_ids[rest.pair_image].tolist()) == [1, 3]
    assert rest.index_of(np.array([3, 2, 1])).tolist() == [1, -1, 0]


def _broken(doc_change):
    doc = instances_doc({1: [CHAIR], 2: [CUP]})
    doc_change(doc)
    return doc


# (change, the error after "bad.json: "): each rule on the fields the pool reads (image ids; objects' image, class
# and crowd flag), the first bad row named; the other fields' rules are validate's (tests/core/test_validate.py)
BROKEN = [
    (lambda d: d.pop("images"), "images: missing field"),
    (lambda d: d.update(images={}), "images: Expected `array`, got `object`"),
    (lambda d: d.update(images=[]), "images: no images"),
    (lambda d: d["images"][1].pop("id"), r"images\[1\]\.id: missing field"),
    (lambda d: d["images"][1].update(id=1), r"images\[1\]\.id: duplicate image id 1"),
    (lambda d: d["images"][0].update(id="7"), r"images\[0\]\.id: Expected `int`, got `str`"),
    (lambda d: d["images"][1].update(id=2.0), r"images\[1\]\.id: Expected `int`, got `float`"),
    (lambda d: d["images"][1].update(id=2**63), r"images\[1\]\.id: Expected `int` <= 9223372036854775807"),
    (lambda d: d["annotations"][1].pop("category_id"), r"annotations\[1\]\.category_id: missing field"),
    (lambda d: d["annotations"][1].update(category_id=None),
     r"annotations\[1\]\.category_id: Expected `int`, got `null`"),
    (lambda d: d["annotations"][0].update(image_id=9), r"annotations\[0\]\.image_id: image 9 is not in images"),
    (lambda d: d["annotations"][0].update(iscrowd=2), r"annotations\[0\]\.iscrowd: expected 0 or 1, got 2"),
    (lambda d: d["annotations"][1].update(iscrowd=True), r"annotations\[1\]\.iscrowd: Expected `int`, got `bool`"),
    (lambda d: d["annotations"].__setitem__(1, 5), r"annotations\[1\]: Expected `object`, got `int`"),
    (lambda d: d["categories"][0].update(name="human"),
     r"categories\[0\]\.name: class id 1 is 'person' in COCO"),
    (lambda d: d.update(categories={"id": 1}), "categories: Expected `array`, got `object`"),
]


@pytest.mark.parametrize(("change", "message"), BROKEN)
def test_broken_documents_name_file_and_field(tmp_path, change, message):
    path = write_doc(tmp_path / "bad.json", _broken(change))
    with pytest.raises(CocoTasksError, match=f"^{path}: {message}") as info:
        read_pool(path)
    assert "\n" not in str(info.value)


def test_categories_are_optional(tmp_path):
    doc = instances_doc({1: [CHAIR, (PERSON, 1)], 2: [CUP]})
    doc["annotations"][0]["segmentation"] = {"counts": "PPn0;5K3M", "size": [480, 640]}
    del doc["categories"]  # optional: no names to check
    pool = read_pool(write_doc(tmp_path / "i.json", doc))
    assert pool.objects == 2 and pool.crowd_objects == 1


@pytest.mark.parametrize(
    ("content", "message"),
    [(None, "file not found"), (b"", "file is empty"), (b"  \n", "not valid JSON"), (b'{"images": [', "not valid JSON"),
     (b"[1, 2]", "Expected `object`, got `array`")],
)
def test_unreadable_files(tmp_path, content, message):
    path = tmp_path / "instances.json"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(CocoTasksError, match=message):
        read_pool(path)


def test_json_errors_point_into_the_file_as_it_stands(tmp_path):
    doc = instances_doc({1: [CHAIR] * 50})
    text = json.dumps(doc)
    path = tmp_path / "bad.json"
    path.write_text(text[:-1] + ",}")  # broken at the very end, after many stripped masks
    with pytest.raises(CocoTasksError) as info:
        read_pool(path)
    assert f"trailing comma in object (byte {len(text)})" in str(info.value)  # the brace after it


def test_images_without_any_annotation(tmp_path):
    pool = read_pool(write_doc(tmp_path / "i.json", instances_doc({4: [], 2: []})))
    assert pool.image_ids.tolist() == [2, 4] and pool.objects == 0 and pool.pair_image.size == 0


def test_the_pool_reads_only_its_columns(tmp_path):
    doc = instances_doc({1: [CHAIR, CHAIR], 2: [CUP]})
    for image in doc["images"]:
        del image["file_name"], image["width"]
    for ann in doc["annotations"]:
        ann["bbox"], ann["id"] = "unread", 1
    pool = read_pool(write_doc(tmp_path / "lean.json", doc))
    assert pool.image_ids.tolist() == [1, 2]
    assert list(zip(pool.pair_image.tolist(), pool.pair_category.tolist(), pool.pair_count.tolist(),
                    strict=True)) == [(0, CHAIR, 2), (1, CUP, 1)]
