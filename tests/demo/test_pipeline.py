"""`cocotasks demo` end to end on a tiny world (every stage, real MobileNetV2 weights when present)."""

from __future__ import annotations

import json
import shutil

import pytest

from cocotasks.cli import main
from cocotasks.io.task_files import find_task_files, read_task_file
from cocotasks.io.votes import read_votes
from cocotasks.pipeline.demo import STAGES, DemoRun, DemoSettings, run_demo, stage_context
from cocotasks.vote_table import VoteTable
from cocotasks.weights import MOBILENET_FILE, hub_checkpoints_dir

TINY = DemoSettings(images=60, train_per_task=12, test_per_task=6, crop_size=32,
                    benchmark_rows=("pick-best-class", "joint-classifier-class", "proposed"), benchmark_seeds=(0,))


@pytest.fixture(scope="module")
def demo_out(tmp_path_factory):
    if not (hub_checkpoints_dir() / MOBILENET_FILE).is_file():
        pytest.skip("MobileNetV2 weights not in torch's hub cache (run `cocotasks setup-weights`)")
    out = tmp_path_factory.mktemp("demo")
    run_demo(out, settings=TINY, progress=False)
    return out


@pytest.mark.slow
def test_report_has_every_stage(demo_out):
    text = (demo_out / "report" / "report.md").read_text()
    assert "synthetic world" in text
    for title in ("Demo world", "Sampling", "Annotation campaign", "Quality control", "Dataset statistics (Table 1)",
                  "Features", "Baselines, ablations and GGNN (Tables 2 and 3)", "Qualitative results (Fig. 3)",
                  "Scene context learned by the GGNN (§5)", "Timings"):
        assert f"## {title}" in text
    assert "32 px instead of the paper's 224 px" in text
    assert "| annotator1 |" in text and "majority of 5, suspension by gold" in text
    assert (demo_out / "report" / "figures" / "quality_accuracy_vs_votes.png").is_file()
    assert (demo_out / "dataset" / "soft_labels_train.json").is_file()
    html = (demo_out / "report" / "report.html").read_text()
    assert "<table>" in html and "<img" in html
    for line in text.splitlines():
        if line.startswith("![") and "](" in line:
            assert (demo_out / "report" / line.split("](")[1].rstrip(")")).is_file()
    assert [name for name, _ in STAGES][-3:] == ["benchmark", "galleries", "context"]
    assert "figures/galleries_gallery_task_1.png" in text and "figures/context_context.png" in text
    assert "with the predictions of the proposed row" in text


@pytest.mark.slow
def test_report_tables_are_the_stages_own_figures(demo_out):
    """Table 1 counts the exported dataset's preferred objects; Table 2 shows the benchmark's own mAP."""
    text = (demo_out / "report" / "report.md").read_text()
    files = find_task_files(demo_out / "dataset" / "annotations")
    chosen = sum(a["category_id"] == 1 for path in files.values() for a in read_task_file(path)["annotations"])
    overall = next(line for line in text.splitlines() if line.startswith("| overall |"))
    assert overall.split("|")[5].strip() == str(chosen)
    runs = demo_out / "benchmark" / "runs" / "pick-best-class"
    gt, det = (json.loads((runs / f"{s}_seed0.json").read_text())["map50"] for s in ("gt", "detections"))
    assert f"| pick best class | {gt:.3f} | 0.386 | {det:.3f} | 0.141 |" in text


@pytest.mark.slow
def test_exported_dataset_is_the_majority_of_the_campaign_votes(demo_out):
    files = find_task_files(demo_out / "dataset" / "annotations")
    assert len(files) == 28
    for split in ("train", "test"):
        votes = read_votes(demo_out / "dataset" / f"votes_{split}.json")
        for task, images in votes.items():
            table = VoteTable.from_votes({task: images})
            labels = dict(zip(table.keys[:, 2].tolist(), table.majority(3).tolist(), strict=True))
            data = read_task_file(files[(task, split)])
            assert {a["id"]: a["category_id"] for a in data["annotations"] if not a["iscrowd"]} == labels
            assert sorted(images) == sorted(img["id"] for img in data["images"])
            assert all(len(ballots) == 5 for ballots in images.values())


@pytest.mark.slow
def test_context_reads_the_benchmarks_model_which_is_its_own_fit(demo_out, tmp_path, monkeypatch):
    """The context stage trains nothing when the benchmark hands back "proposed"; fitting it anew gives
    the same table, so the demo's figures are those of the model the benchmark scored."""
    from cocotasks.model import GGNNEstimator

    checkpoint = demo_out / "benchmark/models/proposed/seed0/checkpoint_epoch20.pt"
    assert checkpoint.is_file()
    shutil.copytree(demo_out / "dataset", tmp_path / "dataset")
    shutil.copyfile(demo_out / "features.h5", tmp_path / "features.h5")
    fresh = DemoRun(tmp_path, TINY, 0, progress=False)
    stage_context(fresh)
    fits = []
    monkeypatch.setattr(GGNNEstimator, "fit", lambda *args, **kwargs: fits.append(args))
    reused = DemoRun(tmp_path / "reused", TINY, 0, progress=False, models={("proposed", 0): checkpoint})
    reused.out.mkdir()
    (reused.out / "dataset").symlink_to(tmp_path / "dataset")
    (reused.out / "features.h5").symlink_to(tmp_path / "features.h5")
    stage_context(reused)
    assert fits == []
    table = (demo_out / "context/context.csv").read_bytes()
    assert (reused.out / "context/context.csv").read_bytes() == table == (tmp_path / "context/context.csv").read_bytes()
    assert reused.sections[0].text == fresh.sections[0].text


def test_demo_refuses_a_file_as_output(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("x")
    with pytest.raises(SystemExit) as exit_info:
        main(["demo", "--out", str(target), "--quiet"])
    assert exit_info.value.code == 2
    assert "is a file" in capsys.readouterr().err
