"""The protocol benchmark measures exactly the switches ``--protocol authors`` turns on."""

import importlib.util
from dataclasses import replace
from pathlib import Path

from cocotasks.model.presets import preset

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_protocol.py"


def test_each_authors_variant_is_that_rows_authors_preset() -> None:
    """benchmarks/bench_protocol.py: the paper row plus the variant's changes is the authors' row."""
    spec = importlib.util.spec_from_file_location("bench_protocol", BENCH)
    bench_protocol = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench_protocol)
    table = bench_protocol.variants(20, 64)
    for name in ("ranker-authors", "classifier-head", "box-swap"):
        row, model, training = table[name]
        paper_model, paper_training = preset(row, "paper")
        authors_model, authors_training = preset(row, "authors")
        assert replace(paper_model, **model) == authors_model
        if training:
            assert replace(paper_training.stretched(20), **training) == authors_training.stretched(20)
    assert table["ranker-schedule"][2]["learning_rates"] == (1e-4,) * 18 + (1e-5, 1e-6)
