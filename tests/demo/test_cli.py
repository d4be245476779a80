"""The ``cocotasks demo-world`` command: outputs, one-line errors, replacing an earlier world."""

from __future__ import annotations

from pathlib import Path

import pytest

from cocotasks.cli import main


def _run(args: list[str]) -> int:
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    return exit_info.value.code


def test_small_world_from_the_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "w"
    main(["demo-world", "--out", str(out), "--images", "12", "--seed", "3", "--quiet"])
    assert "demo world written to" in capsys.readouterr().out
    assert len(list((out / "images").glob("*.jpg"))) == 12
    assert (out / "annotations" / "task_14_test.json").is_file()


def test_unreliable_annotators_join_the_panel(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from cocotasks.demo.world_panel import WorldPanel
    from cocotasks.io.jsonio import load_json
    from cocotasks.io.votes import read_votes
    from cocotasks.vote_table import VoteTable

    out = tmp_path / "w"
    main(["demo-world", "--out", str(out), "--images", "16", "--unreliable", "2", "--quiet"])
    assert "7 annotators (2 unreliable)" in capsys.readouterr().out
    doc = load_json(out / "world.json")
    assert doc["unreliable"] == {"annotator_6": "random", "annotator_7": "contrarian"}
    panel = WorldPanel.load(out)
    assert [a.kind for a in panel.panel] == ["careful"] * 5 + ["random", "contrarian"]
    votes, contrary, total = read_votes(out / "votes_train.json"), 0, 0
    for images in votes.values():
        for ballots in images.values():
            careful = VoteTable.from_votes({0: {0: {n: b for n, b in ballots.items() if n not in doc["unreliable"]}}})
            labels = dict(zip(careful.keys[:, 2].tolist(), careful.majority().tolist(), strict=True))
            contrary += sum(ballots["annotator_7"][a] != v for a, v in labels.items())
            total += len(labels)
    assert contrary / total > 0.9  # the contrarian votes against the careful majority almost everywhere


@pytest.mark.parametrize("args, message", [
    (["--images", "0"], "--images: must be at least 4 (one image in 4 is a test image), got 0"),
    (["--images", "5", "--annotators", "0"], "--annotators: must be at least 1"),
    (["--seed", "-3"], "--seed: must be a non-negative integer, got -3"),
    (["--images", "5", "--unreliable", "-1"], "--unreliable: must be 0 or more, got -1"),
])
def test_bad_numbers_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str], args, message) -> None:
    assert _run(["demo-world", "--out", str(tmp_path / "w"), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and err.count("\n") == 1
    assert not (tmp_path / "w").exists()


def test_refuses_a_folder_with_other_things(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    assert _run(["demo-world", "--out", str(tmp_path), "--small"]) == 2
    assert "not empty and holds no demo world" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_replaces_an_earlier_world_and_keeps_other_files(tmp_path: Path) -> None:
    out = tmp_path / "w"
    main(["demo-world", "--out", str(out), "--images", "8", "--quiet"])
    (out / "report.md").write_text("keep me")
    main(["demo-world", "--out", str(out), "--images", "6", "--seed", "1", "--quiet"])
    assert len(list((out / "images").glob("*.jpg"))) == 6
    assert (out / "report.md").read_text() == "keep me"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary folder left
