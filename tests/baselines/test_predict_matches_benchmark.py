"""`cocotasks predict` then `cocotasks evaluate` on a row's saved model gives the benchmark's AP to the last
digit, for every row that has a checkpoint, on ground-truth boxes and on detections (issue 26).

Both paths write their results files with the same function, so the files are the same byte for byte;
a row whose candidates can score 0 (the ranker's detections under 0.1; pick best class's losing
classes, through the Python API) is where they would part first.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from click.testing import CliRunner

from cocotasks.baselines import benchmark
from cocotasks.baselines.rows import DETECTIONS, ROWS, EstimatorOptions, make_estimator
from cocotasks.cli import cli
from cocotasks.model import GGNNEstimator
from cocotasks.task_results import write_results
from tests.baselines.conftest import BENCHMARK_TASKS as TASKS

LEARNED = [name for name in ROWS if isinstance(make_estimator(name, 0), GGNNEstimator)]
CASES = [(name, setting) for name in LEARNED for setting in ROWS[name].settings]


@pytest.fixture(scope="module")
def benchmark_out(benchmark_inputs: benchmark.BenchmarkInputs, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Every learned row (and pick best class) fitted once (one epoch), evaluated, and the models saved, on one
    torch thread as the tests' `cocotasks predict` (a module fixture comes before the autouse one; another thread
    count may round a sum differently in the last bit, e.g. the scene transformer's image token)."""
    out = tmp_path_factory.mktemp("bench")
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        benchmark.run_benchmark(benchmark_inputs, out, rows=["pick-best-class", *LEARNED], seeds=(0,),
                                progress=False, save_models=LEARNED,
                                options=EstimatorOptions(training={"epochs": 1, "images_per_step": 8}))
    finally:
        torch.set_num_threads(before)
    return out


def _cli(args: list[str]) -> None:
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, f"{args}: {result.output}{result.exception!r}"


def _evaluated_as_the_benchmark(world: Path, predicted: Path, out: Path, row: str, setting: str) -> None:
    """``cocotasks evaluate`` on ``predicted`` gives the benchmark's per-task and mean AP (box and mask)."""
    _cli(["evaluate", "--annotations", str(world / "annotations"), "--predictions", str(predicted),
          "--tasks", ",".join(map(str, TASKS)), "--out", str(predicted / "evaluation")])
    ours = json.loads((predicted / "evaluation" / "evaluation.json").read_text())
    theirs = json.loads(benchmark.run_path(out, row, setting, 0).read_text())
    assert {str(t["task"]): t["ap50"] for t in ours["tasks"]} == theirs["ap50"]
    assert ours["mean_ap50"] == theirs["map50"]
    assert {str(t["task"]): t["mask_ap50"] for t in ours["tasks"] if t["mask_ap50"] is not None} == \
        theirs["mask_ap50"]


def test_every_learned_row_is_covered() -> None:
    assert {"ranker", "classifier", "proposed-fusion", "weighted-aggregation", "no-visual-box"} <= set(LEARNED)
    assert ("ranker", DETECTIONS) in CASES and ("weighted-aggregation", "gt") not in CASES


@pytest.mark.parametrize(("row", "setting"), CASES)
def test_predict_then_evaluate_gives_the_benchmark_ap(small_world: Path, benchmark_out: Path, tmp_path: Path,
                                                     row: str, setting: str) -> None:
    (checkpoint,) = benchmark.model_dir(benchmark_out, row, 0).glob("checkpoint_epoch*.pt")
    on = ["--detections", str(small_world / "detections_test.json")] if setting == DETECTIONS else []
    predicted = tmp_path / "predicted"
    _cli(["predict", "--checkpoint", str(checkpoint), "--annotations", str(small_world / "annotations"),
          "--features", str(small_world / "features.h5"), "--out", str(predicted), *on])
    for task in TASKS:  # the same files: the same rows, scores and masks
        name = f"task_{task}_test.json"
        assert (predicted / name).read_bytes() == \
            (benchmark.predictions_dir(benchmark_out, row, setting, 0) / name).read_bytes()
    _evaluated_as_the_benchmark(small_world, predicted, benchmark_out, row, setting)


@pytest.mark.parametrize("setting", ["gt", DETECTIONS])
def test_python_api_results_give_the_benchmark_ap(small_world: Path, benchmark_out: Path, tmp_path: Path,
                                                  benchmark_data: benchmark.LoadedData, setting: str) -> None:
    """``write_results(est.predict_results(test))`` then ``cocotasks evaluate``: pick best class's losing
    classes (score 0) are not in the files, so the figure is the benchmark's."""
    data = benchmark_data
    estimator = make_estimator("pick-best-class", 0).fit(data.train)
    write_results(estimator.predict_results(data.test[setting]), tmp_path / "predicted", "test")
    _evaluated_as_the_benchmark(small_world, tmp_path / "predicted", benchmark_out, "pick-best-class", setting)


def test_show_draws_no_candidate_the_method_ruled_out(small_world: Path, tmp_path: Path,
                                                      benchmark_data: benchmark.LoadedData) -> None:
    """`cocotasks show` draws each image's top k of the file: a losing class (score 0) is never among them,
    even where the winning class has fewer than k objects in the image."""
    from cocotasks.task_view import load_task_view

    data = benchmark_data
    estimator = make_estimator("pick-best-class", 0).fit(data.train)
    write_results(estimator.predict_results(data.test["gt"]), tmp_path, "test")
    shown = [load_task_view(small_world / "annotations", t, "test", tmp_path).shown(int(i))
             for t in TASKS for i in data.test["gt"].select_tasks([t]).image_ids]
    assert sum(len(s) for s in shown) > 0 and min(s["score"].min() for s in shown if len(s)) > 0
