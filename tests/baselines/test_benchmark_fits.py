"""The benchmark fits each model once: rows that differ only in fusion share a fit, fits in worker
processes give the results of fits in this process, file for file, and the longest fits start first."""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path

import pytest

from cocotasks.baselines import benchmark
from cocotasks.baselines.benchmark import BenchmarkInputs, run_benchmark
from cocotasks.model import GGNNEstimator, load_checkpoint


@pytest.fixture
def inputs(benchmark_inputs: BenchmarkInputs) -> BenchmarkInputs:
    """The shared benchmark inputs on two tasks (the fits are the slow part)."""
    return replace(benchmark_inputs, tasks=(1, 2))


def prediction_files(out: Path, row: str) -> dict[str, bytes]:
    folder = out / "predictions" / row
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*.json"))}


def test_fusion_twins_share_one_fit_per_seed(inputs: BenchmarkInputs, tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """(e) and (f) train the same network (fusion only averages its heads at test): one fit per seed gives
    both rows' predictions exactly as fitting each row alone does."""
    fits = []
    fit = GGNNEstimator.fit

    def counted(self: GGNNEstimator, *args: object, **kwargs: object) -> GGNNEstimator:
        fits.append(self.model.fusion)
        return fit(self, *args, **kwargs)

    monkeypatch.setattr(GGNNEstimator, "fit", counted)
    both = tmp_path / "both"
    report = run_benchmark(inputs, both, rows=["proposed", "proposed-fusion"], seeds=(0, 1),
                           progress=False, save_models=["proposed-fusion"])
    assert fits == [False, False] and report.computed == 8
    run = json.loads((both / "runs/proposed-fusion/detections_seed1.json").read_text())
    assert run["fitted_as"] == "proposed"
    assert prediction_files(both, "proposed") != prediction_files(both, "proposed-fusion")
    for row in ("proposed", "proposed-fusion"):
        alone = tmp_path / row
        run_benchmark(inputs, alone, rows=[row], seeds=(0, 1), progress=False)
        assert prediction_files(alone, row) == prediction_files(both, row)
    assert fits == [False, False, False, False, True, True]
    saved = GGNNEstimator.from_state_dict(load_checkpoint(report.models[("proposed-fusion", 0)]))
    assert saved.model.fusion


def test_fits_in_worker_processes_give_the_same_files(inputs: BenchmarkInputs, tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    pids = tmp_path / "pids"
    pids.mkdir()
    fit = GGNNEstimator.fit

    def recorded(self: GGNNEstimator, *args: object, **kwargs: object) -> GGNNEstimator:
        (pids / f"{os.getpid()}_{self.seed}_{id(self)}").touch()
        return fit(self, *args, **kwargs)

    rows = ["pick-best-class", "classifier", "proposed"]
    one = run_benchmark(inputs, tmp_path / "one", rows=rows, seeds=(0, 1), progress=False)
    monkeypatch.setattr(GGNNEstimator, "fit", recorded)
    two = run_benchmark(inputs, tmp_path / "two", rows=rows, seeds=(0, 1), progress=False, workers=2)
    assert len(list(pids.iterdir())) == 4
    assert all(int(p.name.split("_")[0]) != os.getpid() for p in pids.iterdir())
    for row in rows:
        assert prediction_files(tmp_path / "one", row) == prediction_files(tmp_path / "two", row)
    assert one.tables.markdown == two.tables.markdown


def test_the_longest_fits_start_first_and_the_tables_are_those_of_row_order(inputs: BenchmarkInputs, tmp_path: Path,
                                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """The proposed GGNN's fits cost most (Row.fit_cost), pick best class's nothing; seeds stay in order."""
    started = []
    run_one = benchmark._run_one

    def recorded(seed: int, rows: list, *args: object) -> None:
        started.append((rows[0].row, seed))
        run_one(seed, rows, *args)

    monkeypatch.setattr(benchmark, "_run_one", recorded)
    rows = ["pick-best-class", "classifier", "proposed"]
    longest = run_benchmark(inputs, tmp_path / "longest", rows=rows, seeds=(0, 1), progress=False)
    assert started == [("proposed", 0), ("proposed", 1), ("classifier", 0), ("classifier", 1),
                       ("pick-best-class", 0), ("pick-best-class", 1)]
    monkeypatch.setattr(benchmark, "longest_first", lambda jobs: list(jobs.items()))
    in_row_order = run_benchmark(inputs, tmp_path / "rows", rows=rows, seeds=(0, 1), progress=False)
    assert started[6:] == [(r, s) for r in rows for s in (0, 1)]
    assert longest.tables.markdown == in_row_order.tables.markdown
    for row in rows:
        assert prediction_files(tmp_path / "longest", row) == prediction_files(tmp_path / "rows", row)
