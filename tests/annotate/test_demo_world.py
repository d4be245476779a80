"""The demo world through the campaign: import by CLI, replay its votes through the store, export equals it."""

from __future__ import annotations

import pytest

from cocotasks.annotate import Campaign, export_campaign
from cocotasks.annotate.accounts import add_user
from cocotasks.annotate.submissions import submit_many
from cocotasks.cli import main
from cocotasks.io.task_files import find_task_files, read_task_file
from cocotasks.io.votes import read_votes


@pytest.fixture(scope="module")
def demo_world(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo_world")
    try:
        main(["demo-world", "--out", str(out), "--small", "--quiet"])
    except SystemExit as exc:
        if exc.code:
            pytest.fail(f"demo-world failed with status {exc.code}")
    return out


def test_replayed_votes_export_to_the_worlds_dataset(demo_world, tmp_path):
    db = str(tmp_path / "campaign.db")
    for argv in (
        ["annotate", "init", "--db", db],
        ["annotate", "import", "--db", db, "--instances", str(demo_world / "instances_train.json"),
         "--instances", str(demo_world / "instances_val.json"), "--lists", str(demo_world / "image_lists"),
         "--images", str(demo_world / "images")],
    ):  # fmt: skip
        main(argv)
    store = Campaign.open(db)
    users: dict[str, int] = {}
    for split in ("train", "test"):
        votes = read_votes(demo_world / f"votes_{split}.json")
        per_annotator: dict[str, list] = {}
        for task, images in votes.items():
            for image_id, ballots in images.items():
                for name, ballot in ballots.items():
                    chosen = [ann for ann, vote in ballot.items() if vote]
                    per_annotator.setdefault(name, []).append((task, image_id, chosen))
        for name, choices in per_annotator.items():
            if name not in users:
                users[name] = add_user(store.engine, name).id
            submit_many(store, users[name], choices)
    summary = export_campaign(store, tmp_path / "out", require_complete=True)
    assert summary["incomplete"] == 0
    expected = find_task_files(demo_world / "annotations")
    assert set(find_task_files(tmp_path / "out")) == set(expected)
    for key, path in expected.items():
        ours = read_task_file(tmp_path / "out" / path.name)
        theirs = read_task_file(path)
        assert [i["id"] for i in ours["images"]] == [i["id"] for i in theirs["images"]]
        assert {a["id"]: a["category_id"] for a in ours["annotations"]} == {
            a["id"]: a["category_id"] for a in theirs["annotations"]
        }, key
    assert read_votes(tmp_path / "out" / "votes_test.json") == read_votes(demo_world / "votes_test.json")
