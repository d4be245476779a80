"""Majority vote, agreement and the exported files (released task format, raw votes, completion)."""

from __future__ import annotations

import csv

import pytest
from pycocotools.coco import COCO

from cocotasks.annotate.accounts import add_annotators
from cocotasks.annotate.export import export_campaign
from cocotasks.annotate.submissions import submit
from cocotasks.io.errors import CocoTasksError
from cocotasks.io.image_lists import read_image_list
from cocotasks.io.task_files import read_task_file
from cocotasks.io.votes import read_votes
from tests.annotate.conftest import lease, selectable


def _finish(store, picks):
    """Five annotators do every item; annotator n picks ``picks(n, selectable ids)``."""
    users = add_annotators(store.engine, 5, prefix="sim")
    for n, user in enumerate(users):
        while (item := lease(store, user.id)) is not None:
            chosen = picks(n, selectable(store, item))
            submit(store, user.id, item.task, item.image_id, chosen, not chosen)


def test_export_writes_the_released_format(store, world, tmp_path):
    # objects 0 and 1 chosen by 4 and 3 annotators (preferred), object 2 by 2 (not), the rest by none
    _finish(store, lambda n, ids: [ids[0]] * (n < 4) + [ids[1]] * (n < 3) + [ids[2]] * (n >= 3))
    summary = export_campaign(store, tmp_path / "out")
    assert summary["incomplete"] == 0
    out = tmp_path / "out"
    for task in (1, 10):
        for split in ("train", "test"):
            path = out / f"task_{task}_{split}.json"
            data = read_task_file(path)
            listed = read_image_list(world / "lists" / f"imgIds_task_{task}_{split}.txt")
            assert [img["id"] for img in data["images"]] == listed
            assert len(data["annotations"]) == 5 * len(listed)  # every object, crowds included
            by_image: dict[int, list[dict]] = {}
            for ann in data["annotations"]:
                by_image.setdefault(ann["image_id"], []).append(ann)
            for anns in by_image.values():
                assert [a["category_id"] for a in anns] == [1, 1, 0, 0, 0]
                assert anns[4]["iscrowd"] == 1 and isinstance(anns[3]["segmentation"], dict)
            assert data["info"]["min_votes"] == 3
            COCO(str(path))  # readable by pycocotools
    votes = read_votes(out / "votes_test.json")
    assert set(votes) == {1, 10}
    ballots = next(iter(votes[1].values()))
    assert sorted(ballots) == [f"sim{n}" for n in range(1, 6)]
    assert all(len(b) == 4 for b in ballots.values())  # the four selectable objects, crowd excluded
    rows = list(csv.DictReader((out / "completion.csv").open()))
    assert len(rows) == 12 and all(r["complete"] == "1" and r["votes"] == "5" for r in rows)
    export_campaign(store, tmp_path / "two", min_votes=2)
    lenient = read_task_file(tmp_path / "two" / "task_1_train.json")
    assert [a["category_id"] for a in lenient["annotations"][:5]] == [1, 1, 1, 0, 0]


def test_votes_go_to_their_own_folder_byte_for_byte(store, tmp_path, capsys):
    from tests.annotate.test_cli import run

    _finish(store, lambda n, ids: [ids[0]] * (n < 4) + [ids[1]] * (n < 2))
    together = export_campaign(store, tmp_path / "one")
    apart = export_campaign(store, tmp_path / "dataset/annotations", votes_dir=tmp_path / "dataset")
    side = {"votes_train.json", "votes_test.json", "soft_labels_train.json", "soft_labels_test.json", "completion.csv"}
    tasks = {f"task_{t}_{s}.json" for t in (1, 10) for s in ("train", "test")}
    assert {p.name for p in (tmp_path / "dataset/annotations").iterdir()} == tasks
    assert {p.name for p in (tmp_path / "dataset").iterdir()} == side | {"annotations"}
    assert [p.name for p in apart["files"]] == [p.name for p in together["files"]]
    for one, two in zip(together["files"], apart["files"], strict=True):
        assert two.parent == tmp_path / ("dataset/annotations" if two.name in tasks else "dataset")
        assert one.read_bytes() == two.read_bytes()
    code, out, _ = run(["annotate", "export", "--db", str(tmp_path / "campaign.db"), "--out",
                        str(tmp_path / "cli/annotations"), "--votes-out", str(tmp_path / "cli")], capsys)
    assert code == 0 and f"wrote 9 files to {tmp_path / 'cli/annotations'} and {tmp_path / 'cli'}" in out
    for path in apart["files"]:
        assert (tmp_path / "cli" / path.relative_to(tmp_path / "dataset")).read_bytes() == path.read_bytes()


def test_export_of_an_unfinished_campaign(store, tmp_path):
    with pytest.raises(CocoTasksError, match="12 of 12 items have fewer than 5"):
        export_campaign(store, tmp_path / "out", require_complete=True)
    assert not (tmp_path / "out").exists()
    summary = export_campaign(store, tmp_path / "out")
    assert summary["incomplete"] == 12
    assert not (tmp_path / "out" / "votes_train.json").exists()
    data = read_task_file(tmp_path / "out" / "task_1_train.json")
    assert {a["category_id"] for a in data["annotations"]} == {0}
    with pytest.raises(CocoTasksError, match="--min-votes"):
        export_campaign(store, tmp_path / "bad", min_votes=6)
