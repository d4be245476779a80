"""``cocotasks benchmark`` end to end on the small demo world: tables, resuming, and errors before training."""

from __future__ import annotations

import json
import shutil
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from cocotasks.baselines import benchmark
from cocotasks.baselines.benchmark import BenchmarkInputs, load_data, run_benchmark
from cocotasks.baselines.rows import DETECTIONS, make_estimator
from cocotasks.cli import main
from cocotasks.io.errors import CocoTasksError
from tests.baselines.conftest import write_synthetic_features


def run_cli(args: list[str], capsys: pytest.CaptureFixture) -> tuple[int, str, str]:
    try:
        main(args)
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def bench_args(world: Path, out: Path, *extra: str, features: Path | None = None) -> list[str]:
    return ["benchmark", "--annotations", str(world / "annotations"), "--features",
            str(features or world / "features.h5"), "--detections", str(world / "detections_test.json"),
            "--out", str(out), "--no-progress", *extra]


def test_tables_printed_and_finished_results_reused(small_world: Path, tmp_path: Path,
                                                    capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "bench"
    args = bench_args(small_world, out, "--rows", "pick-best-class,joint-classifier-class", "--seeds", "0,1")
    code, stdout, stderr = run_cli(args, capsys)
    assert code == 0, stderr
    assert "Table 2: comparison to baselines" in stdout and "Table 3: ablations" in stdout
    assert "| pick best class |" in stdout and "| (b) + class input |" in stdout
    runs = sorted(out.glob("runs/*/*.json"))
    assert len(runs) == 8  # 2 rows x 2 settings x 2 seeds
    doc = json.loads((out / "runs/pick-best-class/detections_seed1.json").read_text())
    assert set(doc["ap50"]) == {str(t) for t in range(1, 15)} and doc["setting"] == "detections"
    assert doc["mask_map50"] is None  # the demo detector's results carry no masks
    on_gt = json.loads((out / "runs/pick-best-class/gt_seed1.json").read_text())
    assert on_gt["mask_ap50"].keys() == on_gt["ap50"].keys() and 0 < on_gt["mask_map50"] <= 1
    assert "Box and mask mAP@0.5, beside the published figures" in stdout and "| published |" in stdout
    assert (out / "predictions/pick-best-class/gt/seed0/task_1_test.json").is_file()
    assert "8 results computed, 0 reused" in stderr

    code, _, stderr = run_cli(args, capsys)
    assert code == 0 and "0 results computed, 8 reused" in stderr
    (out / "runs/joint-classifier-class/gt_seed1.json").unlink()
    code, stdout_again, stderr = run_cli(args, capsys)
    assert code == 0 and "1 results computed, 7 reused" in stderr
    assert stdout_again == stdout  # the same seed gives the same figures


def test_changed_inputs_are_recomputed(small_world: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    world = tmp_path / "world"
    shutil.copytree(small_world, world)
    args = bench_args(world, tmp_path / "bench", "--rows", "pick-best-class", "--seeds", "0")
    assert run_cli(args, capsys)[0] == 0
    task_file = world / "annotations" / "task_3_test.json"
    task_file.write_text(task_file.read_text() + "\n")
    code, _, stderr = run_cli(args, capsys)
    assert code == 0 and "2 results computed, 0 reused" in stderr


def test_without_detections_only_the_ground_truth_column(small_world: Path, tmp_path: Path) -> None:
    inputs = BenchmarkInputs(small_world / "annotations", small_world / "features.h5", tasks=(1, 2))
    report = run_benchmark(inputs, tmp_path, rows=["pick-best-class", "weighted-aggregation"], seeds=(0,),
                           progress=False)
    assert report.computed == 1 and set(report.tables.per_task) == {"gt"}
    assert report.notes == ["pick-best-class: detections not run (needs --detections)",
                            "weighted-aggregation: detections not run (needs --detections)"]
    assert report.tables.per_task["gt"].columns.tolist() == ["row", "method", "1", "2", "mAP"]
    report_md = (tmp_path / "report.md").read_text()
    assert "(d) + weighted aggregation" not in report_md  # row (d) reads detections only ...
    assert "## Notes\n\n" in report_md and "- weighted-aggregation: detections not run (needs --detections)\n" \
        in report_md  # ... and the report says why it is missing


def test_ranker_scores_are_rank_scores_over_detections_from_0_1(benchmark_data: benchmark.LoadedData) -> None:
    data = benchmark_data
    test = data.test[DETECTIONS]
    assert test.scores.min() < 0.1  # every row reads the same candidates; the ranker filters itself
    ranker = make_estimator("ranker", 0).fit(data.train)
    results = ranker.predict_results(test)[1]
    by_box = {(r["image_id"], tuple(np.round(r["bbox"], 3))): r["score"] for r in results}
    rows = np.flatnonzero(test.member[:, 0])
    kept = rows[test.scores[rows] >= 0.1]
    assert len(by_box) == len(results) == len(kept)
    for image in np.unique(test.image_index[kept]):
        mine = kept[test.image_index[kept] == image]
        got = sorted(by_box[(int(test.image_ids[image]), tuple(np.round(test.boxes_xywh[k], 3)))] for k in mine)
        n = len(mine)
        assert got == pytest.approx([1 - (r - 1) / n for r in range(n, 0, -1)])  # c alone, not x detection score
    picked = make_estimator("pick-best-class", 0).fit(data.train).predict_results(test)[1]
    assert min(r["score"] for r in picked) >= 0.1


@pytest.mark.parametrize("rows, message", [
    ("classifier,bogus", "--rows: unknown row(s) bogus; valid rows: detector, pick-best-class, ranker"),
    ("detector", "give the images folder (--images DIR)"),
])
def test_bad_rows_fail_before_training(small_world: Path, tmp_path: Path, capsys: pytest.CaptureFixture,
                                       rows: str, message: str) -> None:
    code, _, stderr = run_cli(bench_args(small_world, tmp_path / "bench", "--rows", rows), capsys)
    assert code == 2 and message in stderr and "Traceback" not in stderr
    assert not (tmp_path / "bench").exists()


def test_features_missing_an_object_fail_before_training(small_world: Path, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture) -> None:
    anns = json.loads((small_world / "annotations/task_1_test.json").read_text())["annotations"]
    first_id = next(a["id"] for a in anns if not a["iscrowd"])  # crowd regions are no candidates
    features = tmp_path / "partial.h5"
    write_synthetic_features(small_world, features, drop_object=first_id)
    code, _, stderr = run_cli(bench_args(small_world, tmp_path / "bench", features=features), capsys)
    assert code == 2 and "partial.h5: objects/ids:" in stderr and f"id {first_id}" in stderr
    assert not (tmp_path / "bench").exists()


@pytest.mark.parametrize("case", ["train image", "no test image"])
def test_detections_of_other_images_fail_before_training(small_world: Path, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture, case: str) -> None:
    world = tmp_path / "world"
    shutil.copytree(small_world, world)
    dets = json.loads((world / "detections_test.json").read_text())
    train_image = json.loads((world / "annotations/task_1_train.json").read_text())["images"][0]["id"]
    if case == "train image":
        dets.append({**dets[0], "image_id": train_image})
        expected = f"[{len(dets) - 1}].image_id: image {train_image} is a train image"
    else:
        dets = [{**d, "image_id": 987654} for d in dets]
        expected = "image_id: no detection is on a test image"
    (world / "detections_test.json").write_text(json.dumps(dets))
    code, _, stderr = run_cli(bench_args(world, tmp_path / "bench"), capsys)
    assert code == 2 and expected in stderr and "Traceback" not in stderr
    assert not (tmp_path / "bench").exists()


def test_detections_beyond_the_test_split_are_ignored_with_a_note(small_world: Path, tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture) -> None:
    world = tmp_path / "world"
    shutil.copytree(small_world, world)
    dets = json.loads((world / "detections_test.json").read_text())
    (world / "detections_test.json").write_text(json.dumps(dets + [{**dets[0], "image_id": 987654}]))
    write_synthetic_features(world, world / "features.h5")
    args = bench_args(world, tmp_path / "bench", "--rows", "pick-best-class", "--seeds", "0", "--tasks", "1")
    code, _, stderr = run_cli(args, capsys)
    assert code == 0 and "1 detections on 1 images outside the test split are ignored" in stderr


def test_load_data_reads_every_input_file_once(small_world: Path, json_reads: Counter[Path]) -> None:
    inputs = BenchmarkInputs(small_world / "annotations", small_world / "features.h5",
                             small_world / "detections_test.json")
    data = load_data(inputs, ["pick-best-class", "classifier"])
    task_files = sorted((small_world / "annotations").glob("task_*_*.json"))
    assert json_reads == Counter([*task_files, small_world / "detections_test.json"])
    assert all(m is not None for m in data.test["gt"].masks)  # from the task files read once
    assert data.test[DETECTIONS].task_files is data.test["gt"].task_files is data.ground_truth


def test_load_data_opens_each_feature_file_once(small_world: Path, tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """Two detection sets whose features are in one other file open that file once; a third reads the main one."""
    shutil.copy(small_world / "features.h5", tmp_path / "sets.h5")
    opened: Counter[str] = Counter()

    class Counted(benchmark.FeatureCache):
        def __init__(self, path: str | Path) -> None:
            opened[Path(path).name] += 1
            super().__init__(path)

    monkeypatch.setattr(benchmark, "FeatureCache", Counted)
    detections = small_world / "detections_test.json"
    inputs = BenchmarkInputs(small_world / "annotations", small_world / "features.h5",
                             {"faster": detections, "yolo": detections, "ssd": detections}, tasks=(1,),
                             detection_features={"faster": tmp_path / "sets.h5", "yolo": tmp_path / "sets.h5"})
    data = load_data(inputs, ["classifier"])
    assert opened == Counter({"features.h5": 1, "sets.h5": 1})
    assert set(data.test) == {"gt", "detections-faster", "detections-yolo", "detections-ssd"}


def test_help_lists_rows_with_paper_labels(capsys: pytest.CaptureFixture) -> None:
    code, stdout, _ = run_cli(["benchmark", "--help"], capsys)
    assert code == 0 and "pick-best-class           pick best class" in stdout
    assert "joint-ggnn-class          (c) joint GGNN + class" in stdout
    assert "scene-transformer-fusion  scene transformer + fusion (ours)" in stdout


def test_detector_row_trains_once_and_fills_the_detections_column(small_world: Path, tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "bench"
    args = bench_args(small_world, out, "--rows", "detector", "--seeds", "0,1", "--tasks", "1,2",
                      "--images", str(small_world / "images"), "--detector-iterations", "2",
                      "--detector-size", "64", "--threads", "1")
    code, stdout, stderr = run_cli(args, capsys)
    assert code == 0, stderr
    assert [p.name for p in out.glob("runs/detector/*.json")] == ["detections_seed0.json"]
    ours = json.loads((out / "runs/detector/detections_seed0.json").read_text())["map50"]
    assert f"| object detector | – | – | {ours:.3f} | 0.206 |" in stdout
    results = json.loads((out / "predictions/detector/detections/seed0/task_2_test.json").read_text())
    assert all(r["category_id"] == 1 for r in results)


def test_an_interrupted_run_resumes(small_world: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    inputs = BenchmarkInputs(small_world / "annotations", small_world / "features.h5", tasks=(1, 2))
    rows = ["pick-best-class", "no-visual"]
    real = benchmark.make_estimator

    def interrupted(name: str, seed: int, options: object = None) -> object:
        if name == "no-visual" and seed == 1:
            raise KeyboardInterrupt
        return real(name, seed, options)

    monkeypatch.setattr(benchmark, "make_estimator", interrupted)
    with pytest.raises(KeyboardInterrupt):  # the longest fits first: no-visual's, then pick best class's
        run_benchmark(inputs, tmp_path, rows=rows, seeds=(0, 1), progress=False)
    assert [str(p.relative_to(tmp_path)) for p in tmp_path.glob("runs/*/*.json")] == ["runs/no-visual/gt_seed0.json"]
    monkeypatch.setattr(benchmark, "make_estimator", real)
    report = run_benchmark(inputs, tmp_path, rows=rows, seeds=(0, 1), progress=False)
    assert (report.computed, report.reused) == (3, 1)


def test_a_reused_run_builds_each_rows_estimator_once(small_world: Path, tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """With every result reused, a rerun builds one estimator per row: its settings, read once for both the
    results' fingerprint and the training key."""
    inputs = BenchmarkInputs(small_world / "annotations", small_world / "features.h5", tasks=(1,))
    rows = ["pick-best-class", "no-visual"]
    run_benchmark(inputs, tmp_path, rows=rows, seeds=(0, 1), progress=False)
    built: Counter[str] = Counter()
    real = benchmark.make_estimator

    def counted(name: str, seed: int, options: object = None) -> object:
        built[name] += 1
        return real(name, seed, options)

    monkeypatch.setattr(benchmark, "make_estimator", counted)
    report = run_benchmark(inputs, tmp_path, rows=rows, seeds=(0, 1), progress=False)
    assert (report.computed, report.reused) == (0, 4)
    assert built == Counter(rows)


def test_saved_model_is_the_fit_that_made_the_results(small_world: Path, benchmark_inputs: BenchmarkInputs,
                                                       tmp_path: Path, capsys: pytest.CaptureFixture,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    """`--save-models` keeps the benchmark's fit as a train checkpoint: `cocotasks predict` on it writes the
    benchmark's own prediction files byte for byte; a rerun reuses it, a missing one is refitted."""
    from cocotasks.model import GGNNEstimator

    out = tmp_path / "bench"
    args = bench_args(small_world, out, "--rows", "pick-best-class,proposed", "--seeds", "0", "--tasks", "1,2",
                      "--save-models", "proposed")
    code, _, stderr = run_cli(args, capsys)
    assert code == 0, stderr
    checkpoint = out / "models/proposed/seed0/checkpoint_epoch3.pt"
    assert [p.name for p in out.glob("models/*/*/*")] == [checkpoint.name]  # the preset's 3 epochs, one file
    predicted = tmp_path / "predicted"
    code, _, stderr = run_cli(["predict", "--checkpoint", str(checkpoint), "--annotations",
                               str(small_world / "annotations"), "--features", str(small_world / "features.h5"),
                               "--out", str(predicted)], capsys)
    assert code == 0, stderr
    for task in (1, 2):
        name = f"task_{task}_test.json"
        assert (predicted / name).read_bytes() == (out / "predictions/proposed/gt/seed0" / name).read_bytes()

    def no_fit(*args: object, **kwargs: object) -> None:
        raise AssertionError("refitted")

    monkeypatch.setattr(GGNNEstimator, "fit", no_fit)
    inputs = replace(benchmark_inputs, tasks=(1, 2))
    report = run_benchmark(inputs, out, rows=["pick-best-class", "proposed"], seeds=(0,), progress=False,
                           save_models=["proposed"])
    assert (report.computed, report.reused) == (0, 4) and report.models == {("proposed", 0): checkpoint}
    monkeypatch.undo()
    checkpoint.unlink()
    report = run_benchmark(inputs, out, rows=["pick-best-class", "proposed"], seeds=(0,), progress=False,
                           save_models=["proposed"])
    assert (report.computed, report.reused) == (2, 2) and checkpoint.is_file()
    with pytest.raises(CocoTasksError, match="--save-models: 'pick-best-class' is not a learned row of this run"):
        run_benchmark(inputs, out, rows=["pick-best-class"], seeds=(0,), progress=False,
                      save_models=["pick-best-class"])


def test_saved_model_check_reads_the_checkpoint_as_it_is_now(small_world: Path, tmp_path: Path) -> None:
    """The saved-model check (tensors mapped, not read) sees the fingerprint the file holds now: a checkpoint
    rewritten with another fingerprint is not reused, and is again once the fingerprint is back."""
    from cocotasks.baselines.rows import EstimatorOptions

    inputs = BenchmarkInputs(small_world / "annotations", small_world / "features.h5", tasks=(1,))
    run_benchmark(inputs, tmp_path, rows=["classifier"], seeds=(0,), progress=False, save_models=["classifier"],
                  options=EstimatorOptions(training={"images_per_step": 8}))
    fingerprint = json.loads((tmp_path / "runs/classifier/gt_seed0.json").read_text())["fingerprint"]
    checkpoint = benchmark.model_dir(tmp_path, "classifier", 0) / "checkpoint_epoch3.pt"
    assert benchmark.saved_model(tmp_path, "classifier", 0, fingerprint) == checkpoint
    state = torch.load(checkpoint, weights_only=True)
    torch.save({**state, "run": {**state["run"], "fingerprint": "another"}}, checkpoint)
    assert benchmark.saved_model(tmp_path, "classifier", 0, fingerprint) is None
    torch.save(state, checkpoint)
    assert benchmark.saved_model(tmp_path, "classifier", 0, fingerprint) == checkpoint


def test_finetune_trains_the_learned_rows_from_the_images(small_world: Path, tmp_path: Path) -> None:
    # a few CPU steps through MobileNetV2 (random start: no weights file needed) at 32 px
    from cocotasks.baselines.rows import EstimatorOptions
    from cocotasks.model.finetune import FinetuneConfig

    tiny = FinetuneConfig(weights="MobileNet_V2_Weights.IMAGENET1K_V1", pretrained=False, crop_size=32, workers=0)
    options = EstimatorOptions(training={"epochs": 1, "images_per_step": 16}, finetune=tiny)
    assert make_estimator("classifier", 0, options).finetune == tiny
    assert make_estimator("ranker", 0, options).finetune == tiny
    assert make_estimator("no-visual", 0, options).finetune is None  # reads no pixels
    inputs = BenchmarkInputs(small_world / "annotations", None, detections=small_world / "detections_test.json",
                             images=small_world / "images", tasks=(2,))
    report = run_benchmark(inputs, tmp_path, rows=["classifier", "ranker"], seeds=(0,), options=options,
                           progress=False)
    assert report.computed == 4
    for row in ("classifier", "ranker"):
        for setting in ("gt", "detections"):
            doc = json.loads((tmp_path / f"runs/{row}/{setting}_seed0.json").read_text())
            assert doc["ap50"]["2"] is not None and 0.0 <= doc["ap50"]["2"] <= 1.0
    with pytest.raises(CocoTasksError, match="--finetune trains from the pixels"):
        run_benchmark(BenchmarkInputs(small_world / "annotations", None), tmp_path, rows=["classifier"],
                      options=options, progress=False)


def test_paper_switches_reach_the_estimators(small_world: Path, tmp_path: Path, capsys: pytest.CaptureFixture,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    import cocotasks.baselines.benchmark_cli as cli_module

    seen = {}

    def capture(inputs: BenchmarkInputs, out: str, rows: object, seeds: object, options: object,
                progress: bool, save_models: object) -> None:
        seen.update(inputs=inputs, options=options)
        raise SystemExit(0)

    monkeypatch.setattr(cli_module, "run_benchmark", capture)
    args = ["benchmark", "--annotations", str(small_world / "annotations"), "--images", str(small_world / "images"),
            "--out", str(tmp_path), "--detector-paper", "--finetune", "--finetune-weights",
            "MobileNet_V2_Weights.IMAGENET1K_V1",
            "--crop-size", "64"]
    assert run_cli(args, capsys)[0] == 0
    options = seen["options"]
    assert options.detector["backbone_weights"] == "ResNet101_Weights.IMAGENET1K_V1"  # the authors' torchvision 0.2.1
    assert (options.detector["min_size"], options.detector["learning_rate"]) == (800, 1e-4)
    assert (options.detector["iterations"], options.detector["batch_size"]) == (20_000, 4)
    assert (options.finetune.weights, options.finetune.crop_size) == ("MobileNet_V2_Weights.IMAGENET1K_V1", 64)
    assert seen["inputs"].features is None
    detector = make_estimator("detector", 0, options)
    assert (detector.backbone_weights, detector.min_size, detector.learning_rate, detector.iterations) == (
        "ResNet101_Weights.IMAGENET1K_V1", 800, 1e-4, 20_000)
    assert options.protocol == "paper"


def test_protocol_reaches_every_switch(small_world: Path, tmp_path: Path, capsys: pytest.CaptureFixture,
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    import cocotasks.baselines.benchmark_cli as cli_module

    seen = {}

    def capture(inputs: BenchmarkInputs, out: str, rows: object, seeds: object, options: object,
                progress: bool, save_models: object) -> None:
        seen["options"] = options
        raise SystemExit(0)

    monkeypatch.setattr(cli_module, "run_benchmark", capture)
    base = ["benchmark", "--annotations", str(small_world / "annotations"), "--features", "f.h5",
            "--out", str(tmp_path)]
    switches = {"paper": [], "authors": []}
    for protocol in switches:
        assert run_cli([*base, "--protocol", protocol], capsys)[0] == 0
        options = seen["options"]
        ranker, classifier = make_estimator("ranker", 0, options), make_estimator("classifier", 0, options)
        box, fusion = make_estimator("no-visual-box", 0, options), make_estimator("proposed-fusion", 0, options)
        switches[protocol] = [ranker.model.rank_n, ranker.training.learning_rates, classifier.model.two_logit,
                              box.model.box_normalisation, fusion.training.clip, fusion.training.cap_replacement,
                              fusion.training.images_per_step]
    assert switches["paper"] == ["image", (1e-4, 1e-4, 1e-4), False, "image", "step", False, 1]
    assert switches["authors"] == ["global", (1e-4, 1e-5, 1e-6), True, "swapped", "per-image", True, 1]
    assert run_cli(base, capsys)[0] == 0 and seen["options"].protocol == "paper"  # the default
    # the pick best class and detector rows are the same under both protocols
    assert make_estimator("pick-best-class", 0, seen["options"]).get_params() == {"min_score": 0.1}


def test_a_rerun_with_other_settings_is_refused_naming_them(small_world: Path, tmp_path: Path,
                                                           capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "bench"

    def args(epochs: str, folder: Path = out) -> list[str]:
        return bench_args(small_world, folder, "--rows", "proposed", "--seeds", "0", "--tasks", "2", "--epochs", epochs,
                          "--images-per-step", "16")

    code, _, stderr = run_cli(args("2"), capsys)
    assert code == 0, stderr
    record = json.loads((out / "provenance.json").read_text())
    assert record["command"] == "benchmark" and record["toolkit_version"] == "0.1.0"
    assert (record["settings"]["epochs"], record["settings"]["images_per_step"]) == (2, 16)
    assert record["inputs"]["detections"]["size"] == (small_world / "detections_test.json").stat().st_size
    report = (out / "report.md").read_text()
    assert "## Settings of this run (provenance.json)" in report and "- epochs: 2\n" in report
    before = {p: p.read_bytes() for p in out.glob("runs/*/*.json")}
    code, _, stderr = run_cli(args("1"), capsys)
    assert code == 2 and stderr.count("\n") == 1
    assert "other settings (epochs 2 -> 1)" in stderr and "use another output folder" in stderr
    assert {p: p.read_bytes() for p in out.glob("runs/*/*.json")} == before  # nothing replaced
    code, _, stderr = run_cli(args("1", tmp_path / "bench_1"), capsys)
    assert code == 0, stderr


def test_several_detection_sets_give_one_column_each(small_world: Path, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture) -> None:
    from cocotasks.io.feature_file import write_feature_file
    from tests.baselines.conftest import TAG

    detections = json.loads((small_world / "detections_test.json").read_text())
    yolo = detections[::2]  # another detector: other boxes, other positions, its own feature file
    (tmp_path / "yolo.json").write_text(json.dumps(yolo))
    rng = np.random.default_rng(1)
    write_feature_file(tmp_path / "yolo.h5", TAG, np.zeros(0), np.zeros(0), np.zeros((0, TAG.feature_dim)),
                       np.arange(len(yolo)), np.array([d["image_id"] for d in yolo]),
                       np.array([d["bbox"] for d in yolo]), rng.normal(size=(len(yolo), TAG.feature_dim)))
    out = tmp_path / "bench"
    args = ["benchmark", "--annotations", str(small_world / "annotations"), "--features",
            str(small_world / "features.h5"), "--detections", f"faster={small_world / 'detections_test.json'}",
            "--detections", f"yolo={tmp_path / 'yolo.json'}", "--detection-features", f"yolo={tmp_path / 'yolo.h5'}",
            "--rows", "pick-best-class,classifier", "--seeds", "0", "--tasks", "1,2", "--epochs", "1",
            "--images-per-step", "16", "--out", str(out), "--no-progress"]
    code, stdout, stderr = run_cli(args, capsys)
    assert code == 0, stderr
    assert sorted(p.name for p in out.glob("runs/classifier/*.json")) == [
        "detections-faster_seed0.json", "detections-yolo_seed0.json", "gt_seed0.json"]
    figure = {s: json.loads((out / f"runs/classifier/{s}_seed0.json").read_text())["map50"]
              for s in ("gt", "detections-faster", "detections-yolo")}
    header = ("| Method | ground-truth boxes (ours) | ground-truth boxes (paper) | detections (faster) (ours) "
              "| detections (faster) (paper) | detections (yolo) (ours) | detections (yolo) (paper) |")
    assert header in stdout
    assert (f"| classifier | {figure['gt']:.3f} | 0.616 | {figure['detections-faster']:.3f} | 0.288 "
            f"| {figure['detections-yolo']:.3f} | 0.291 |") in stdout
    assert "| pick best class |" in stdout and "| 0.141 |" in stdout  # no YOLO figure in the paper: –
    record = json.loads((out / "provenance.json").read_text())
    assert record["inputs"]["detections-yolo"]["size"] == (tmp_path / "yolo.json").stat().st_size
    assert "detections-yolo features" in record["inputs"]
    code, _, stderr = run_cli([*args, "--detection-features", "nope=x.h5"], capsys)
    assert code == 2 and stderr == "error: --detection-features: no detection set named nope\n"
