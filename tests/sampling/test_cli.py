"""``cocotasks sample`` and ``cocotasks sample check`` end to end on hand-made instances files."""

from __future__ import annotations

import hashlib
import json

import pytest

from cocotasks.cli import main
from cocotasks.io.image_lists import read_image_list
from cocotasks.sampling import check_image_lists, read_pool, sample_image_lists
from tests.sampling.instances_factory import CUP, strata_world, write_doc


def run(argv, capsys):
    """Run the CLI in-process; return (exit status, stdout, stderr)."""
    try:
        main([str(a) for a in argv])
        code = 0
    except SystemExit as exc:
        code = exc.code
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture
def world(tmp_path):
    return write_doc(tmp_path / "instances.json", strata_world(60, 60, 60, 60))


def sample_args(instances, out, *extra, split="train", per_task=50, seed=0):
    return ["sample", "--instances", instances, "--split", split, "--per-task", per_task, "--seed", seed,
            "--out", out, *extra]


def test_writes_released_format_lists_and_manifest(tmp_path, world, capsys):
    out = tmp_path / "lists"
    code, stdout, _ = run(sample_args(world, out, "--tasks", "1,3"), capsys)
    assert code == 0 and "wrote 2 train lists of 50 images" in stdout
    assert sorted(p.name for p in out.iterdir()) == [
        "imgIds_task_1_train.txt", "imgIds_task_3_train.txt", "sampling_manifest.json"]
    ids = read_image_list(out / "imgIds_task_1_train.txt")
    assert len(ids) == 50 and ids == sorted(set(ids))
    manifest = json.loads((out / "sampling_manifest.json").read_text())
    entry = manifest["splits"]["train"]
    assert entry["instances"]["sha256"] == hashlib.sha256(world.read_bytes()).hexdigest()
    assert entry["seed"] == 0 and entry["per_task"] == 50 and entry["pool_images"] == 240
    assert entry["tool"]["name"] == "cocotasks"
    task1 = entry["tasks"]["1"]
    assert task1["strata"]["several_categories"] == {"pool": 60, "quota": 20, "carried_in": 0, "taken": 20,
                                                     "shortfall": 0}
    assert task1["list_sha256"] == hashlib.sha256((out / "imgIds_task_1_train.txt").read_bytes()).hexdigest()
    assert sorted(entry["tasks"]) == ["1", "3"]


def test_byte_identical_whatever_the_json_order(tmp_path, capsys):
    doc = strata_world(60, 60, 60, 60)
    plain = write_doc(tmp_path / "plain.json", doc)
    shuffled = write_doc(tmp_path / "shuffled.json", doc, shuffle_seed=5, indent=1)
    assert plain.read_bytes() != shuffled.read_bytes()
    for name, path in (("a", plain), ("b", shuffled)):
        assert run(sample_args(path, tmp_path / name), capsys)[0] == 0
    for t in range(1, 15):
        a = (tmp_path / "a" / f"imgIds_task_{t}_train.txt").read_bytes()
        assert a == (tmp_path / "b" / f"imgIds_task_{t}_train.txt").read_bytes()
    manifests = [json.loads((tmp_path / n / "sampling_manifest.json").read_text())["splits"]["train"] for n in "ab"]
    assert manifests[0]["tasks"] == manifests[1]["tasks"]


def test_another_seed_gives_another_sample(tmp_path, world, capsys):
    run(sample_args(world, tmp_path / "a", seed=1), capsys)
    run(sample_args(world, tmp_path / "b", seed=2), capsys)
    a = read_image_list(tmp_path / "a" / "imgIds_task_1_train.txt")
    b = read_image_list(tmp_path / "b" / "imgIds_task_1_train.txt")
    assert a != b and len(set(a)) == len(set(b)) == 50


def test_shortfall_is_reported_on_stderr_and_in_the_manifest(tmp_path, capsys):
    instances = write_doc(tmp_path / "i.json", strata_world(several=4, one_several=60, single=60, none=60))
    code, _, stderr = run(sample_args(instances, tmp_path / "out", "--tasks", "1"), capsys)
    assert code == 0
    assert ("warning: task 1 (step on something): stratum several_categories holds 4 images for a quota of 20; "
            "16 moved to one_category_several_instances") in stderr
    strata = json.loads((tmp_path / "out" / "sampling_manifest.json").read_text())["splits"]["train"]["tasks"]["1"]
    assert strata["strata"]["several_categories"]["shortfall"] == 16
    assert strata["strata"]["one_category_several_instances"]["carried_in"] == 16


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (["--strict", "--tasks", "1"], "--strict: task 1 (step on something): stratum several_categories holds 4"),
        (["--tasks", "1,99"], "unknown task number(s) [99]"),
        (["--tasks", "1,x"], "--tasks: expected comma-separated task numbers"),
        (["--tasks", ","], "--tasks: expected comma-separated task numbers"),
        (["--mix", "0.5,0.5,0.5,0"], "--mix: shares must sum to 1"),
        (["--per-task", "500"], "pool holds 184 images, fewer than the 500 per task"),
        (["--catalogue", "missing.json"], "missing.json: file not found"),
    ],
)
def test_errors_are_one_line_and_write_nothing(tmp_path, capsys, change, message):
    instances = write_doc(tmp_path / "i.json", strata_world(several=4, one_several=60, single=60, none=60))
    out = tmp_path / "out"
    args = sample_args(instances, out)
    if "--per-task" in change:
        args = args[: args.index("--per-task")] + args[args.index("--per-task") + 2 :]
    code, _, stderr = run(args + change, capsys)
    assert code == 2
    assert message in stderr and stderr.startswith("error: ") and stderr.count("\n") == 1
    assert not out.exists()


IMAGE_1 = b'{"id": 1, "width": 640, "height": 480, "file_name": "1.jpg"}'


@pytest.mark.parametrize(("content", "message"), [
    (b"", "file is empty"),
    (b'{"images": [}', "not valid JSON"),
    (b'{"annotations": []}', "images: missing field"),
    (b'{"images": [%s, %s], "annotations": []}' % (IMAGE_1, IMAGE_1), "images[1].id: duplicate image id 1"),
    (b'{"images": [{"id": "1"}], "annotations": []}', "images[0].id: Expected `int`, got `str`"),
])
def test_broken_instances_file(tmp_path, capsys, content, message):
    instances = tmp_path / "i.json"
    instances.write_bytes(content)
    code, _, stderr = run(sample_args(instances, tmp_path / "out"), capsys)
    assert code == 2 and f"error: {instances}: " in stderr and message in stderr
    assert not (tmp_path / "out").exists()


def test_overlapping_splits_are_refused_unless_told(tmp_path, capsys):
    world = write_doc(tmp_path / "instances.json", strata_world(100, 100, 100, 100))
    out = tmp_path / "lists"
    assert run(sample_args(world, out, per_task=20), capsys)[0] == 0
    train_ids = set().union(*(read_image_list(out / f"imgIds_task_{t}_train.txt") for t in range(1, 15)))

    code, _, stderr = run(sample_args(world, out, split="test", per_task=10), capsys)
    assert code == 2 and f"pool images are already in the train lists of {out}" in stderr
    assert not list(out.glob("*_test.txt"))

    assert run(sample_args(world, out, "--exclude-other-split", split="test", per_task=10), capsys)[0] == 0
    test_ids = set().union(*(read_image_list(out / f"imgIds_task_{t}_test.txt") for t in range(1, 15)))
    assert test_ids and not test_ids & train_ids
    manifest = json.loads((out / "sampling_manifest.json").read_text())
    assert sorted(manifest["splits"]) == ["test", "train"]
    other = manifest["splits"]["test"]["other_split"]
    assert other["excluded"] == other["shared_with_pool"] == len(train_ids)
    assert manifest["splits"]["test"]["pool_images"] == 400 - len(train_ids)

    assert run(sample_args(world, out, "--allow-overlap", split="test", per_task=10), capsys)[0] == 0
    code, _, stderr = run(sample_args(world, out, "--allow-overlap", "--exclude-other-split", split="test"), capsys)
    assert code == 2 and "exclude each other" in stderr


def test_other_split_lists_elsewhere(tmp_path, world, capsys):
    run(sample_args(world, tmp_path / "train", per_task=20), capsys)
    code, _, stderr = run(sample_args(world, tmp_path / "test", "--other-split-lists", tmp_path / "train",
                                      split="test", per_task=20), capsys)
    assert code == 2 and "already in the train lists" in stderr
    code, _, stderr = run(sample_args(world, tmp_path / "t2", "--other-split-lists", tmp_path / "nowhere",
                                      split="test"), capsys)
    assert code == 2 and "other split's list directory not found" in stderr


def test_catalogue_file_changes_the_useful_categories(tmp_path, world, capsys):
    catalogue = tmp_path / "catalogue.json"
    catalogue.write_text(json.dumps({"format": "cocotasks-catalogue/1", "tasks": [
        {"number": 1, "name": "hold a drink", "prompt": "Pick what you would drink from.",
         "supercategories": ["kitchen"]}]}))
    assert run(sample_args(world, tmp_path / "out", "--catalogue", catalogue, "--mix", "1,0,0,0"), capsys)[0] == 0
    entry = json.loads((tmp_path / "out" / "sampling_manifest.json").read_text())["splits"]["train"]
    assert entry["catalogue"]["sha256"] == hashlib.sha256(catalogue.read_bytes()).hexdigest()
    assert CUP in entry["tasks"]["1"]["useful_category_ids"] and list(entry["tasks"]) == ["1"]
    # only the "none" images of the world hold a kitchen object, and alone: nothing has several
    assert entry["tasks"]["1"]["strata"]["several_categories"]["pool"] == 0


def test_check_reports_the_strata_of_lists(tmp_path, world, capsys):
    out = tmp_path / "lists"
    run(sample_args(world, out, "--tasks", "1", "--mix", "0,1,0,0", per_task=30), capsys)
    code, stdout, _ = run(["sample", "check", "--lists", out, "--instances", world, "--json", tmp_path / "c.json"],
                          capsys)
    assert code == 0
    assert "step on something" in stdout and "30 (100%)" in stdout
    rows = json.loads((tmp_path / "c.json").read_text())
    assert rows == [{"split": "train", "task": 1, "name": "step on something", "listed": 30, "unknown": 0,
                     "several_categories": 0, "one_category_several_instances": 30, "single_instance": 0,
                     "no_useful_object": 0}]


def test_check_counts_unknown_images_and_shared_ones(tmp_path, world, capsys):
    lists = tmp_path / "lists"
    lists.mkdir()
    (lists / "imgIds_task_2_test.txt").write_text("1\n2\n999999\n")
    (tmp_path / "ref").mkdir()
    (tmp_path / "ref" / "imgIds_task_2_test.txt").write_text("2\n999999\n5\n")
    table = check_image_lists(lists, world, reference=tmp_path / "ref")
    row = table.iloc[0].to_dict()
    assert (row["task"], row["split"], row["listed"], row["unknown"], row["in_reference"]) == (2, "test", 3, 1, 2)
    assert row["several_categories"] == 2
    code, _, stderr = run(["sample", "check", "--lists", lists, "--instances", world, "--tasks", "5"], capsys)
    assert code == 2 and "no image lists imgIds_task_{5}_{train,test}.txt" in stderr


def test_api_without_out_writes_nothing(tmp_path, world):
    result = sample_image_lists(world, "test", per_task=12, seed=4, tasks=[2, 2, 5])
    assert list(result.image_lists) == [2, 5] and all(len(v) == 12 for v in result.image_lists.values())
    assert result.written == [] and sorted(p.name for p in tmp_path.iterdir()) == ["instances.json"]
    again = sample_image_lists(world, "test", per_task=12, seed=4, tasks=[2, 5])
    assert again.image_lists == result.image_lists


def test_help_and_usage(capsys):
    code, stdout, _ = run(["sample", "--help"], capsys)
    assert code == 0 and "check" in stdout and "--exclude-other-split" in stdout and "Shortfall rule" in stdout
    code, stdout, _ = run(["sample", "check", "--help"], capsys)
    assert code == 0 and "--lists" in stdout
    code, _, stderr = run(["sample", "--split", "train", "--out", "x"], capsys)
    assert code == 2 and "Missing option '--instances'" in stderr


def test_lists_left_from_an_earlier_run_are_named(tmp_path, world, capsys):
    out = tmp_path / "lists"
    run(sample_args(world, out, "--tasks", "1,2"), capsys)
    code, _, stderr = run(sample_args(world, out, "--tasks", "1"), capsys)
    assert code == 0 and f"warning: {out} still holds train lists of tasks [2] from an earlier run" in stderr
    assert list(json.loads((out / "sampling_manifest.json").read_text())["splits"]["train"]["tasks"]) == ["1"]


def test_api_takes_a_pool_read_once(tmp_path, world):
    pool = read_pool(world)
    train = sample_image_lists(pool, "train", per_task=30, seed=2, out=tmp_path / "a")
    assert train.image_lists == sample_image_lists(world, "train", per_task=30, seed=2).image_lists
    assert [p.name for p in train.written][-1] == "sampling_manifest.json" and len(train.written) == 15
