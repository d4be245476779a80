"""`cocotasks predict` then `cocotasks evaluate` on a row's saved model gives the benchmark's AP to the last
digit, for every row that has a checkpoint, on ground-truth boxes and on detections (issue 26).

Both paths write their results files with the same function, so a row whose results hold candidates
scored 0 (the ranker's detections under 0.1) is where they would part first.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from cocotasks.baselines.benchmark import BenchmarkInputs, model_dir, run_benchmark, run_path
from cocotasks.baselines.rows import ROWS, EstimatorOptions, make_estimator
from cocotasks.cli import cli
from cocotasks.model import GGNNEstimator

LEARNED = [name for name in ROWS if isinstance(make_estimator(name, 0), GGNNEstimator)]
CASES = [(name, setting) for name in LEARNED for setting in ROWS[name].settings]
TASKS = (1, 2, 3)


@pytest.fixture(scope="module")
def benchmark_out(small_world: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Every learned row fitted once (one epoch), its results evaluated and its model saved."""
    out = tmp_path_factory.mktemp("bench")
    inputs = BenchmarkInputs(small_world / "annotations", small_world / "features.h5",
                             detections=small_world / "detections_test.json", tasks=TASKS)
    run_benchmark(inputs, out, rows=LEARNED, seeds=(0,), progress=False, save_models=LEARNED,
                  options=EstimatorOptions(training={"epochs": 1, "images_per_step": 8}))
    return out


def _cli(args: list[str]) -> None:
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, f"{args}: {result.output}{result.exception!r}"


def test_every_learned_row_is_covered() -> None:
    assert {"ranker", "classifier", "proposed-fusion", "weighted-aggregation", "no-visual-box"} <= set(LEARNED)
    assert ("ranker", "detections") in CASES and ("weighted-aggregation", "gt") not in CASES


@pytest.mark.parametrize(("row", "setting"), CASES)
def test_predict_then_evaluate_gives_the_benchmark_ap(small_world: Path, benchmark_out: Path, tmp_path: Path,
                                                     row: str, setting: str) -> None:
    (checkpoint,) = model_dir(benchmark_out, row, 0).glob("checkpoint_epoch*.pt")
    on = ["--detections", str(small_world / "detections_test.json")] if setting == "detections" else []
    annotations = str(small_world / "annotations")
    _cli(["predict", "--checkpoint", str(checkpoint), "--annotations", annotations,
          "--features", str(small_world / "features.h5"), "--out", str(tmp_path / "predicted"), *on])
    _cli(["evaluate", "--annotations", annotations, "--predictions", str(tmp_path / "predicted"),
          "--tasks", ",".join(map(str, TASKS)), "--out", str(tmp_path / "evaluation")])
    ours = json.loads((tmp_path / "evaluation" / "evaluation.json").read_text())
    theirs = json.loads(run_path(benchmark_out, row, setting, 0).read_text())
    assert {str(t["task"]): t["ap50"] for t in ours["tasks"]} == theirs["ap50"]
    assert ours["mean_ap50"] == theirs["map50"]
    assert {str(t["task"]): t["mask_ap50"] for t in ours["tasks"] if t["mask_ap50"] is not None} == \
        theirs["mask_ap50"]
