"""The protocol benchmark reports its figures as the benchmark's tables do: mean ± sample std over seeds."""

import importlib.util
import json
from pathlib import Path

import pytest

from cocotasks.baselines.tables import build_tables
from tests.baselines.test_tables import run

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_protocol.py"


def test_protocol_benchmark_reports_the_tables_mean_and_std(tmp_path: Path) -> None:
    """benchmarks/bench_protocol.py reads a benchmark folder's figures with the tables' sample std."""
    spec = importlib.util.spec_from_file_location("bench_protocol", BENCH)
    bench_protocol = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench_protocol)
    runs = [{**run("classifier", setting, seed, {1: ap}), "fit_seconds": 1.0}
            for setting, aps in (("gt", (0.5, 0.7, 0.9)), ("detections", (0.2, 0.3, 0.7)))
            for seed, ap in enumerate(aps)]
    for doc in runs:
        (tmp_path / "runs/classifier").mkdir(parents=True, exist_ok=True)
        (tmp_path / f"runs/classifier/{doc['setting']}_seed{doc['seed']}.json").write_text(json.dumps(doc))
    figures = bench_protocol.from_benchmark(tmp_path, "classifier")["map50"]
    summary = build_tables(runs, ["classifier"], [1]).summary.set_index("setting")
    for setting in ("gt", "detections"):
        assert figures[setting] == pytest.approx((summary.loc[setting, "mean"], summary.loc[setting, "std"]))
    assert figures["gt"][1] == pytest.approx(0.2)  # sqrt((0.2² + 0 + 0.2²) / 2), not the population 0.163
