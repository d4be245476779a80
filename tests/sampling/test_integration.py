"""``cocotasks sample`` on real COCO (coco128), against the released lists, and on the demo world."""

from __future__ import annotations

import hashlib
import json

import pytest

from cocotasks.cli import COMMANDS
from cocotasks.io.image_lists import read_image_list
from tests.sampling.test_cli import run


@pytest.fixture(scope="module")
def coco128(shared_data):
    return shared_data / "coco128" / "annotations" / "instances_train2017.json"


def _union(directory, split):
    return set().union(*(read_image_list(directory / f"imgIds_task_{t}_{split}.txt") for t in range(1, 15)))


def test_coco128_train_and_test_splits(tmp_path, coco128, capsys):
    out = tmp_path / "lists"
    code, _, stderr = run(["sample", "--instances", coco128, "--split", "train", "--per-task", 40, "--seed", 3,
                           "--out", out], capsys)
    assert code == 0
    assert "warning: task 7 (dig hole): stratum several_categories holds" in stderr  # few sports scenes
    manifest = json.loads((out / "sampling_manifest.json").read_text())["splits"]["train"]
    assert manifest["instances"]["sha256"] == hashlib.sha256(coco128.read_bytes()).hexdigest()
    assert manifest["instances"] == {**manifest["instances"], "images": 128, "non_crowd_objects": 929,
                                     "crowd_objects": 10}
    for t in range(1, 15):
        ids = read_image_list(out / f"imgIds_task_{t}_train.txt")
        assert len(ids) == len(set(ids)) == 40
        strata = manifest["tasks"][str(t)]["strata"]
        assert sum(s["taken"] for s in strata.values()) == 40 and strata["random"]["shortfall"] == 0

    again = tmp_path / "again"
    run(["sample", "--instances", coco128, "--split", "train", "--per-task", 40, "--seed", 3, "--out", again], capsys)
    for t in range(1, 15):
        name = f"imgIds_task_{t}_train.txt"
        assert (out / name).read_bytes() == (again / name).read_bytes()

    # COCO 2017 files hold both 2014 splits: drawing the test split from the same file is refused...
    code, _, stderr = run(["sample", "--instances", coco128, "--split", "test", "--per-task", 10, "--out", out],
                          capsys)
    assert code == 2 and "already in the train lists" in stderr
    # ... unless the train images are left out of the pool
    code, _, _ = run(["sample", "--instances", coco128, "--split", "test", "--per-task", 10, "--out", out,
                      "--exclude-other-split"], capsys)
    assert code == 0 and _union(out, "test") and not _union(out, "test") & _union(out, "train")


def test_check_released_lists_against_coco128(tmp_path, shared_data, coco128, capsys):
    released = shared_data / "coco-tasks" / "image_lists"
    code, stdout, _ = run(["sample", "check", "--lists", released, "--instances", coco128,
                           "--json", tmp_path / "check.json"], capsys)
    assert code == 0
    rows = json.loads((tmp_path / "check.json").read_text())
    assert len(rows) == 28
    assert {(r["split"], r["listed"]) for r in rows} == {("train", 3600), ("test", 900)}
    known = sum(r["listed"] - r["unknown"] for r in rows)
    assert known == 306  # COCO128 images in the released lists (shared/README)
    assert all(r["several_categories"] + r["one_category_several_instances"] + r["single_instance"]
               + r["no_useful_object"] == r["listed"] - r["unknown"] for r in rows)
    assert f"{63000 - 306} of 63000 listed images are not in the instances file(s)" in stdout
    # the release's union over tasks (SPEC §3): 30,304 train and 9,505 test ids, an image in up to 9 tasks
    assert "train: 30304 distinct images over 14 lists, each in at most 9" in stdout
    assert "test: 9505 distinct images over 14 lists" in stdout


def test_regenerated_lists_compared_with_the_released_ones(tmp_path, shared_data, coco128, capsys):
    released = shared_data / "coco-tasks" / "image_lists"
    out = tmp_path / "regen"
    run(["sample", "--instances", coco128, "--split", "train", "--per-task", 30, "--tasks", "2,10", "--out", out],
        capsys)
    code, stdout, _ = run(["sample", "check", "--lists", out, "--instances", coco128, "--reference", released,
                           "--split", "train"], capsys)
    assert code == 0 and "in_reference" in stdout
    lines = [line for line in stdout.splitlines() if "sit comfortably" in line or "serve wine" in line]
    assert len(lines) == 2


@pytest.mark.skipif("demo-world" not in COMMANDS, reason="cocotasks demo-world not available")
def test_demo_world_splits(tmp_path, capsys):
    world = tmp_path / "world"
    assert run(["demo-world", "--out", world, "--small", "--seed", 1, "--quiet"], capsys)[0] == 0
    out = tmp_path / "lists"
    for split, instances, n in (("train", "instances_train.json", 20), ("test", "instances_val.json", 8)):
        code, stdout, _ = run(["sample", "--instances", world / instances, "--split", split, "--per-task", n,
                               "--seed", 1, "--out", out], capsys)
        assert code == 0 and f"wrote 14 {split} lists of {n} images" in stdout
    assert not _union(out, "train") & _union(out, "test")
    code, stdout, _ = run(["sample", "check", "--lists", out, "--instances", world / "instances_train.json",
                           "--instances", world / "instances_val.json"], capsys)
    assert code == 0 and "0 of 392 listed images are not in the instances file(s)" in stdout
