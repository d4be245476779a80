"""Reading the sampling pool: fields kept, masks skipped, every layout parsed alike, clean errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cocotasks.io import jsonio
from cocotasks.io.errors import CocoTasksError
from cocotasks.sampling import pool as pool_module
from cocotasks.sampling.pool import merge_pools, pool_from_instances, read_pool
from tests.sampling.instances_factory import BED, CHAIR, CUP, PERSON, instances_doc, write_doc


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
def test_fast_reader_matches_a_full_parse_whatever_the_layout(tmp_path, full_reads, indent):
    doc = instances_doc({1: [CHAIR, BED, (PERSON, 1)], 2: [CUP], 3: []})
    doc["annotations"][1]["segmentation"] = {"counts": "PPn0;5K3M", "size": [480, 640]}  # compressed RLE
    doc["annotations"][0]["segmentation"] = [[1, 2, 3, 4, 5, 6], [-1.5e2, 2, 3.0, 4, 5, 6]]
    doc["info"] = {"description": 'a string holding "segmentation": [[1, 2]] and [[3]]'}
    compact = tmp_path / "compact.json"
    compact.write_bytes(json.dumps(doc, separators=(",", ":")).encode())
    spaced = write_doc(tmp_path / "spaced.json", doc, indent=indent)
    expected = pool_from_instances(doc, "x")
    for path in (compact, spaced):
        pool = read_pool(path)
        for field in ("image_ids", "pair_image", "pair_category", "pair_count"):
            assert np.array_equal(getattr(pool, field), getattr(expected, field))
        assert pool.crowd_objects == 1
    assert full_reads == []  # every layout fits the typed scan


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


# (change, message, full_read): full_read tells whether the typed scan refuses the file, so that the
# message comes from reading it again in full, or accepts it and the checks on its columns fail.
BROKEN = [
    (lambda d: d.pop("images"), "images: missing field or not a list", True),
    (lambda d: d.update(images={}), "images: missing field or not a list", True),
    (lambda d: d.update(images=[]), "images: no images", False),
    (lambda d: d["images"][1].pop("id"), r"images\[1\]\.id: missing field", True),
    (lambda d: d["images"][1].update(id=1), r"images\[1\]\.id: duplicate image id 1", False),
    (lambda d: d["images"][0].update(id="7"), r"images\[0\]\.id: expected an integer, got '7'", True),
    (lambda d: d["images"][1].update(id=2.0), r"images\[1\]\.id: expected an integer, got 2\.0", True),
    (lambda d: d["images"][1].update(id=2**63), r"images\[1\]\.id: expected an integer, got 9223372036854775808", True),
    (lambda d: d["annotations"][1].pop("category_id"), r"annotations\[1\]\.category_id: missing field", True),
    (lambda d: d["annotations"][1].update(category_id=None),
     r"annotations\[1\]\.category_id: expected an integer, got None", True),
    (lambda d: d["annotations"][0].update(image_id=9), r"annotations\[0\]\.image_id: image 9 is not in images", False),
    (lambda d: d["annotations"][0].update(iscrowd=2), r"annotations\[0\]\.iscrowd: expected 0 or 1, got 2", False),
    (lambda d: d["annotations"][1].update(iscrowd=True),
     r"annotations\[1\]\.iscrowd: expected an integer, got True", True),
    (lambda d: d["annotations"].__setitem__(1, 5), r"annotations\[1\]: expected an object", True),
    (lambda d: d["categories"][0].update(name="human"),
     r"categories\[0\]\.name: class id 1 is 'person' in COCO", False),
    (lambda d: d.update(categories={"id": 1}), "categories: expected a list", False),
]


@pytest.fixture
def full_reads(monkeypatch):
    """The paths that ``read_pool`` read again in full (the typed scan refused them)."""
    paths = []

    def load_json(path):
        paths.append(path)
        return jsonio.load_json(path)

    monkeypatch.setattr(pool_module, "load_json", load_json)
    return paths


@pytest.mark.parametrize(("change", "message", "full_read"), BROKEN)
def test_broken_documents_name_file_and_field(tmp_path, full_reads, change, message, full_read):
    path = write_doc(tmp_path / "bad.json", _broken(change))
    with pytest.raises(CocoTasksError, match=message) as info:
        read_pool(path)
    assert str(info.value).startswith(str(path)) and "\n" not in str(info.value)
    assert full_reads == ([path] if full_read else [])


def test_sound_files_are_read_in_one_scan(tmp_path, full_reads):
    doc = instances_doc({1: [CHAIR, (PERSON, 1)], 2: [CUP]})
    doc["annotations"][0]["segmentation"] = {"counts": "PPn0;5K3M", "size": [480, 640]}
    del doc["categories"]  # optional: no names to check
    pool = read_pool(write_doc(tmp_path / "i.json", doc))
    assert full_reads == [] and pool.objects == 2 and pool.crowd_objects == 1


@pytest.mark.parametrize(
    ("content", "message"),
    [(None, "file not found"), (b"", "file is empty"), (b"  \n", "file is empty"), (b'{"images": [', "not valid JSON"),
     (b"[1, 2]", "expected a COCO instances object")],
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
    assert f"(char {len(text) - 1})" in str(info.value)  # the comma's offset in the file


def test_images_without_any_annotation(tmp_path):
    pool = read_pool(write_doc(tmp_path / "i.json", instances_doc({4: [], 2: []})))
    assert pool.image_ids.tolist() == [2, 4] and pool.objects == 0 and pool.pair_image.size == 0
