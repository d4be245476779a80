"""Reading both formats, and bad input: one-line errors, nothing written."""

from __future__ import annotations

import json

import pytest

from cocotasks.analysis.inputs import load_dataset, load_votes
from cocotasks.analysis.report import run_stats
from cocotasks.io.errors import CocoTasksError
from cocotasks.io.votes import write_votes

from .conftest import LABELS, VOTES, coco_object, write_world


def _positives_only(directory, task, split, images, objects):
    """A positives-only file: all images, preferred objects only, renumbered ids, category = task index."""
    anns = [{**coco_object(a), "COCO_category_id": coco_object(a)["category_id"], "category_id": task - 1, "id": n}
            for n, a in enumerate(objects)]
    categories = [{"id": t, "name": f"t{t}", "supercategory": "object"} for t in range(14)]
    doc = {"info": "COCO-Tasks Dataset", "images": [{"id": i, "width": 640, "height": 480} for i in images],
           "annotations": anns, "categories": categories}
    directory.mkdir(exist_ok=True)
    (directory / f"coco_task_{split}{task}.json").write_text(json.dumps(doc))


def test_positives_only_is_recognised(tmp_path):
    folder = tmp_path / "variant"
    _positives_only(folder, 1, "test", [200, 201], [6])
    _positives_only(folder, 2, "test", [200, 201, 202], [9, 7])
    dataset = load_dataset(folder)
    assert (dataset.format, dataset.complete) == ("positives-only", False)
    assert (dataset.splits, dataset.tasks) == (["test"], [1, 2])
    assert len(dataset.images) == 5 and (dataset.objects["preferred"] == 1).all()
    assert sorted(dataset.objects.loc[dataset.objects["task"] == 2, "coco_category_id"]) == [15, 65]


def _fails(tmp_path, annotations, votes, match):
    out = tmp_path / "out"
    with pytest.raises(CocoTasksError, match=match) as info:
        run_stats(annotations, out, votes=votes, progress=False)
    assert "\n" not in str(info.value)
    assert not out.exists()
    return str(info.value)


def test_vote_for_object_missing_from_annotations(tmp_path, world):
    annotations, _ = world
    votes = tmp_path / "bad.json"
    write_votes(votes, {1: {100: {"a": {1: 1, 2: 0, 3: 0, 99: 1}}}})
    message = _fails(tmp_path, annotations, [votes], "object 99 is not in task 1's annotations")
    assert message.startswith(f"{votes}: 1.100.a.99:")


def test_vote_for_image_outside_the_task(tmp_path, world):
    annotations, _ = world
    votes = tmp_path / "bad.json"
    write_votes(votes, {2: {101: {"a": {4: 1}}}})
    _fails(tmp_path, annotations, [votes], "image 101 is not among task 2's images")


def test_vote_for_unknown_task(tmp_path, world):
    annotations, _ = world
    votes = tmp_path / "bad.json"
    write_votes(votes, {7: {100: {"a": {1: 1}}}})
    _fails(tmp_path, annotations, [votes], "votes for task 7")


def test_annotator_with_partial_coverage(tmp_path, world):
    annotations, _ = world
    votes = tmp_path / "bad.json"
    write_votes(votes, {1: {100: {"a": {1: 1, 2: 0, 3: 0}, "b": {1: 1}}}})
    _fails(tmp_path, annotations, [votes], r"1\.100\.b: annotator voted on 1 of the 3 objects")


def test_same_vote_in_two_files(tmp_path, world):
    annotations, votes = world
    _fails(tmp_path, annotations, [votes, votes], "also appears in an earlier votes file")


def test_task_without_images(tmp_path):
    labels = {**LABELS, (2, "test"): {}}
    annotations = write_world(tmp_path, labels)
    _fails(tmp_path, annotations, [], "task_2_test.json: images: task 2 has no images")


def test_missing_split_and_bad_folder(tmp_path, world):
    annotations, _ = world
    (annotations / "task_2_test.json").unlink()
    _fails(tmp_path, annotations, [], "missing task files for split test: tasks \\[2\\]")
    _fails(tmp_path, tmp_path / "nowhere", [], "annotations folder not found")


def test_votes_spread_over_two_files_are_merged(tmp_path, world):
    annotations, _ = world
    first, second = tmp_path / "v1.json", tmp_path / "v2.json"
    write_votes(first, {1: {100: VOTES[1][100]}})
    write_votes(second, {1: {101: VOTES[1][101]}})
    votes = load_votes([first, second], load_dataset(annotations))
    assert len(votes) == 13 and votes["annotator"].nunique() == 3


def test_same_vote_twice_in_one_file(tmp_path, world):
    annotations, _ = world
    votes = tmp_path / "bad.json"
    votes.write_text('{"1": {"101": {"a": {"4": 1, "5": 0, "05": 1}}}}')
    message = _fails(tmp_path, annotations, [votes], "appears twice in this file")
    assert message.startswith(f"{votes}: 1.101.a.5:")


def test_vote_checks_name_the_first_bad_vote_in_file_order(tmp_path, world):
    annotations, _ = world
    first, second = tmp_path / "v1.json", tmp_path / "v2.json"
    write_votes(first, {1: {100: VOTES[1][100]}})
    write_votes(second, {1: {101: {"a": {4: 1, 5: 1}, "b": {4: 1, 5: 1}, "c": {5: 0}}}})
    message = _fails(tmp_path, annotations, [first, second], "annotator voted on 1 of the 2 objects")
    assert message.startswith(f"{second}: 1.101.c:")


def test_one_annotators_votes_on_an_image_split_over_two_files(tmp_path, world):
    annotations, _ = world
    first, second = tmp_path / "v1.json", tmp_path / "v2.json"
    write_votes(first, {1: {100: {"a": {1: 1, 2: 0}, "b": {1: 1, 2: 1, 3: 0}}}})
    write_votes(second, {1: {100: {"a": {3: 0}}}})
    votes = load_votes([first, second], load_dataset(annotations))
    assert votes[["annotator", "ann_id"]].values.tolist() == [["a", 1], ["a", 2], ["b", 1], ["b", 2], ["b", 3],
                                                             ["a", 3]]
    write_votes(second, {1: {100: {"c": {3: 0}}}})
    message = _fails(tmp_path, annotations, [first, second], "annotator voted on 2 of the 3 objects")
    assert message.startswith(f"{first}: 1.100.a:")


def test_annotator_without_votes_is_no_error(tmp_path, world):
    annotations, _ = world
    votes = tmp_path / "v.json"
    write_votes(votes, {1: {100: {**VOTES[1][100], "d": {}}, 101: {"d": {}}}})
    frame = load_votes([votes], load_dataset(annotations))
    assert len(frame) == 9 and set(frame["annotator"]) == {"a", "b", "c"}


def test_object_in_two_tasks_keeps_the_first_tasks_class(tmp_path):
    annotations = write_world(tmp_path)
    path = annotations / "task_2_train.json"
    doc = json.loads(path.read_text())
    doc["annotations"][0]["COCO_category_id"] = 99  # object 1, a chair in task 1's file
    path.write_text(json.dumps(doc))
    objects = load_dataset(annotations).objects
    assert objects.loc[objects["ann_id"] == 1, ["task", "coco_category_id"]].values.tolist() == [[1, 62], [2, 62]]


def test_image_in_both_splits_of_a_task(tmp_path):
    labels = {**LABELS, (1, "test"): {200: {6: 0, 7: 0}, 101: {4: 0, 5: 1}}}
    annotations = write_world(tmp_path, labels)
    dataset = load_dataset(annotations)
    task_1 = dataset.objects[(dataset.objects["task"] == 1) & (dataset.objects["image_id"] == 101)]
    assert task_1[["split", "ann_id", "preferred"]].values.tolist() == [["train", 4, 1], ["test", 4, 0],
                                                                     ["train", 5, 1], ["test", 5, 1]]
    votes = tmp_path / "v.json"
    write_votes(votes, VOTES)
    assert len(load_votes([votes], dataset)) == 13
