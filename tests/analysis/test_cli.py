"""``cocotasks stats`` end to end: hand-made world, the released test split, the demo world."""

from __future__ import annotations

import io
import json

import pandas as pd
import pytest

from cocotasks.analysis.report import run_stats
from cocotasks.analysis.table_formats import NOT_COMPUTABLE
from cocotasks.cli import COMMANDS, main
from cocotasks.io.votes import write_votes

from .conftest import VOTES

TABLE1 = ["table1.csv", "table1.md", "table1.tex"]
FIGURES = ["chosen_by_class", "preferred_per_image", "agreement_per_task"]


def _run(argv: list[str]) -> None:
    main(argv)


def test_stats_writes_tables_figures_and_agreement(tmp_path, world, capsys):
    annotations, votes = world
    out = tmp_path / "out"
    _run(["stats", "--annotations", str(annotations), "--votes", str(votes), "--out", str(out), "--quiet",
          "--class-tasks", "1,2", "--histogram-tasks", "2"])
    assert "wrote" in capsys.readouterr().out
    table = pd.read_csv(out / "table1.csv", keep_default_na=False)
    assert list(table["task"]) == ["1", "2", "overall"]
    assert table.loc[1, "fleiss_kappa"] == NOT_COMPUTABLE and float(table.loc[0, "fleiss_kappa"]) == pytest.approx(0.55)
    md = (out / "table1.md").read_text()
    assert "| 1 | step on something | 2 | 5 | 3 | 2 | 0.867 | 0.550 | 0.700 |" in md
    assert "Fleiss' $\\kappa$" in (out / "table1.tex").read_text()
    for name in FIGURES:
        assert (out / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
        assert (out / f"{name}.pdf").read_bytes()[:4] == b"%PDF"
    priors = pd.read_csv(out / "class_priors.csv")
    assert list(priors.columns) == ["task", "coco_category_id", "name", "instances", "preferred", "fraction"]
    annotators = pd.read_csv(out / "annotator_agreement.csv")
    assert annotators.loc[0, "annotator"] == "b"  # the only annotator outvoted (object 2)
    flips = pd.read_csv(out / "dawid_skene.csv")
    assert list(flips["task"]) == ["1", "overall"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["votes"] == 13 and summary["annotators"] == 3 and "table1.tex" in summary["files"]
    assert not any("differs from their majority" in n for n in summary["notes"])


def test_labels_that_disagree_with_the_votes_are_noted(tmp_path, world):
    annotations, _ = world
    votes = tmp_path / "votes.json"
    write_votes(votes, {1: {100: {r: {1: 0, 2: 0, 3: 0} for r in "abc"}}})  # object 1 is labelled preferred
    stats = run_stats(annotations, tmp_path / "out", votes=[votes], progress=False)
    assert "1 voted objects carry a label that differs from their majority vote (2k > n)" in stats.notes


def test_rerun_without_votes_drops_stale_agreement(tmp_path, world):
    annotations, votes = world
    out = tmp_path / "out"
    _run(["stats", "--annotations", str(annotations), "--votes", str(votes), "--out", str(out), "--quiet"])
    _run(["stats", "--annotations", str(annotations), "--out", str(out), "--quiet", "--no-dawid-skene"])
    assert not (out / "agreement_per_task.png").exists() and not (out / "annotator_agreement.csv").exists()
    assert (out / "table1.csv").exists()


def test_bad_votes_exit_2_with_one_line_and_no_output(tmp_path, world, capsys):
    annotations, _ = world
    votes = tmp_path / "bad.json"
    write_votes(votes, {1: {100: {"a": {42: 1}}}})
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as info:
        _run(["stats", "--annotations", str(annotations), "--votes", str(votes), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert info.value.code == 2
    assert err.startswith("error: ") and err.count("\n") == 1 and "42" in err
    assert not out.exists()


def test_unknown_figure_task_is_an_error(tmp_path, world):
    with pytest.raises(SystemExit) as info:
        _run(["stats", "--annotations", str(world[0]), "--out", str(tmp_path / "o"), "--class-tasks", "9"])
    assert info.value.code == 2 and not (tmp_path / "o").exists()


def test_released_test_split_positives_only(tmp_path, shared_data):
    folder = shared_data / "coco-tasks" / "test_preferred"
    out = tmp_path / "real"
    _run(["stats", "--annotations", str(folder), "--out", str(out), "--quiet"])
    table = pd.read_csv(out / "table1.csv", keep_default_na=False).set_index("task")
    for task in range(1, 15):
        anns = json.loads((folder / f"coco_task_test{task}.json").read_text())["annotations"]
        row = table.loc[str(task)]
        assert int(row["objects_chosen"]) == len(anns)
        assert int(row["selected_categories"]) == len({a["COCO_category_id"] for a in anns})
        assert row["objects_of_selected_categories"] == row["intra_class_differentiations"] == NOT_COMPUTABLE
        assert row["annotation_consistency"] == NOT_COMPUTABLE
    assert int(table.loc["4", "selected_categories"]) == 25  # SPEC §2: 25 classes chosen for task 4
    assert not (out / "class_priors.csv").exists()
    assert (out / "chosen_by_class.png").exists() and (out / "preferred_per_image.pdf").exists()


@pytest.mark.slow
@pytest.mark.skipif("demo-world" not in COMMANDS, reason="demo-world command not registered yet")
def test_demo_world_stats(tmp_path):
    world = tmp_path / "world"
    _run(["demo-world", "--out", str(world), "--small"])
    out = tmp_path / "stats"
    _run(["stats", "--annotations", str(world / "annotations"), "--votes", str(world / "votes_train.json"),
          "--votes", str(world / "votes_test.json"), "--out", str(out), "--quiet"])
    table = pd.read_csv(out / "table1.csv", keep_default_na=False).set_index("task")
    overall = table.loc["overall"]
    assert int(overall["objects_chosen"]) > 0
    assert 0 < float(overall["annotation_consistency"]) <= 1
    assert NOT_COMPUTABLE not in set(overall.astype(str))
    assert (out / "agreement_per_task.png").exists() and (out / "class_priors.csv").exists()
    assert len(pd.read_csv(io.StringIO((out / "dawid_skene.csv").read_text()))) == len(table)


def test_stats_narrowed_with_tasks(tmp_path, shared_data):
    folder = shared_data / "coco-tasks" / "test_preferred"
    _run(["stats", "--annotations", str(folder), "--out", str(tmp_path / "o"), "--quiet", "--tasks", "3,10"])
    table = pd.read_csv(tmp_path / "o" / "table1.csv", keep_default_na=False)
    assert table["task"].tolist()[:2] == ["3", "10"] and len(table) <= 3  # the two tasks (and a total row)
    anns = json.loads((folder / "coco_task_test10.json").read_text())["annotations"]
    assert int(table.set_index("task").loc["10", "objects_chosen"]) == len(anns)


def test_stats_tasks_leave_out_empty_task_files_and_other_tasks_votes(tmp_path, world, capsys):
    annotations, votes = world
    for split in ("train", "test"):
        (annotations / f"task_9_{split}.json").write_bytes(
            json.dumps({"images": [], "annotations": [], "categories": []}).encode())
    with pytest.raises(SystemExit):
        _run(["stats", "--annotations", str(annotations), "--out", str(tmp_path / "o"), "--quiet"])
    assert "task 9 has no images (leave it out with --tasks)" in capsys.readouterr().err
    write_votes(votes, {**VOTES, 3: {300: {"a": {30: 1}}}})  # a task the annotations lack
    with pytest.raises(SystemExit):
        _run(["stats", "--annotations", str(annotations), "--votes", str(votes), "--out", str(tmp_path / "o"),
              "--quiet", "--tasks", "1,2,9"])
    assert "task 9 has no images" in capsys.readouterr().err
    for split in ("train", "test"):
        (annotations / f"task_9_{split}.json").unlink()
    with pytest.raises(SystemExit):
        _run(["stats", "--annotations", str(annotations), "--votes", str(votes), "--out", str(tmp_path / "o"),
              "--quiet"])
    assert "votes for task 3, which the annotations" in capsys.readouterr().err
    _run(["stats", "--annotations", str(annotations), "--votes", str(votes), "--out", str(tmp_path / "o"),
          "--quiet", "--tasks", "1,2"])
    agreement = pd.read_csv(tmp_path / "o" / "agreement.csv")
    assert agreement["task"].astype(str).tolist()[0] == "1" and "3" not in agreement["task"].astype(str).tolist()
