"""`cocotasks demo` end to end on a tiny world (every stage, real MobileNetV2 weights when present)."""

from __future__ import annotations

import dataclasses
import json

import pytest

from cocotasks.cli import main
from cocotasks.io.errors import CocoTasksError
from cocotasks.io.task_files import find_task_files, read_task_file
from cocotasks.io.votes import read_votes
from cocotasks.pipeline.demo import STAGES, DemoRun, DemoSettings, run_demo, stage_context
from cocotasks.vote_table import VoteTable
from cocotasks.weights import weights_available

TINY = DemoSettings(images=60, train_per_task=12, test_per_task=6, crop_size=32,
                    benchmark_rows=("pick-best-class", "joint-classifier-class", "proposed"), benchmark_seeds=(0,))


@pytest.fixture(scope="module")
def demo_out(tmp_path_factory):
    if not weights_available():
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
    galleries = sorted(p.name for p in (demo_out / "galleries").glob("gallery_task_*.png"))  # drawn by two processes
    tests = sorted(f"gallery_task_{t}.png" for t, _ in find_task_files(demo_out / "dataset" / "annotations", "test"))
    assert galleries == tests and f"all {len(tests)} galleries are in `galleries/`" in text
    timings = [line.split("|")[1:4] for line in text.split("## Timings")[1].splitlines() if line.startswith("| ")]
    stages = [(name.strip(), float(wall), float(cpu)) for name, wall, cpu in timings[1:]]
    assert [name for name, *_ in stages] == [name for name, _ in STAGES] + ["total"]
    for k in (1, 2):
        assert stages[-1][k] == pytest.approx(sum(stage[k] for stage in stages[:-1]), abs=0.05 * len(STAGES))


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
def test_context_reads_the_benchmarks_fit_of_e_or_of_f_which_is_the_same_network(demo_out, tmp_path, monkeypatch):
    """The context stage trains nothing: it reads the benchmark's fit of the proposed network, saved as row (e),
    or as row (f) when the run has only (f) (fusion only averages the heads at test): both give the same table."""
    from cocotasks.baselines.benchmark import BenchmarkInputs, run_benchmark
    from cocotasks.baselines.rows import EstimatorOptions
    from cocotasks.model import GGNNEstimator
    from cocotasks.pipeline.demo import TRAINING

    assert (demo_out / "benchmark/models/proposed/seed0/checkpoint_epoch20.pt").is_file()
    fusion_only = DemoRun(tmp_path, dataclasses.replace(TINY, benchmark_rows=("proposed-fusion",)), 0, progress=False)
    (tmp_path / "dataset").symlink_to(demo_out / "dataset")
    (tmp_path / "features.h5").symlink_to(demo_out / "features.h5")
    report = run_benchmark(BenchmarkInputs(fusion_only.dataset / "annotations", fusion_only.features),
                           tmp_path / "benchmark", rows=["proposed-fusion"], seeds=(0,), progress=False,
                           options=EstimatorOptions(training=TRAINING), save_models=["proposed-fusion"])
    fusion_only.models.update(report.models)
    monkeypatch.setattr(GGNNEstimator, "fit", lambda *args, **kwargs: pytest.fail("the context stage trained"))
    stage_context(fusion_only)
    assert (tmp_path / "context/context.csv").read_bytes() == (demo_out / "context/context.csv").read_bytes()


def test_the_context_stage_needs_the_proposed_network_among_the_rows(tmp_path):
    run = DemoRun(tmp_path, dataclasses.replace(TINY, benchmark_rows=("pick-best-class",)), 0, progress=False)
    with pytest.raises(CocoTasksError, match="need one of proposed, proposed-fusion for the context stage"):
        stage_context(run)


def test_demo_refuses_a_file_as_output(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("x")
    with pytest.raises(SystemExit) as exit_info:
        main(["demo", "--out", str(target), "--quiet"])
    assert exit_info.value.code == 2
    assert "is a file" in capsys.readouterr().err
