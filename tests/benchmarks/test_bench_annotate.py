"""The load benchmark's summary over rounds: the median and range of each p95, and the rounds that met the target."""

import importlib.util
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_annotate.py"


def _bench():
    spec = importlib.util.spec_from_file_location("bench_annotate", BENCH)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("bench_annotate", module)
    spec.loader.exec_module(module)
    return module


def _round(backend: str, next_p95: float, submit_p95: float) -> dict:
    return {"backend": backend, "shape": (2, 4), "one_request": False, "next_p95_ms": next_p95,
            "submit_p95_ms": submit_p95, "next_server_p95_ms": next_p95 - 5, "submit_server_p95_ms": submit_p95 - 5,
            "job_p95_ms": next_p95 + submit_p95}


def test_rounds_give_the_median_and_range_of_each_p95_and_the_rounds_that_met_the_target(capsys) -> None:
    rounds = [_round("postgres", 30.0, 18.0), _round("sqlite", 12.0, 11.0), _round("postgres", 19.0, 15.0),
              _round("postgres", 22.0, 21.0)]
    _bench().print_rounds(rounds, 20.0)
    lines = capsys.readouterr().out.splitlines()
    assert lines == [
        "postgres 2x4, 3 rounds, p95 median (range): next 22.0 (19.0-30.0), submit 18.0 (15.0-21.0), server next 17.0 "
        "(14.0-25.0), server submit 13.0 (10.0-16.0), submit to next job 43.0 (34.0-48.0); target met in 1 of 3",
        "sqlite 2x4, 1 rounds, p95 median (range): next 12.0 (12.0-12.0), submit 11.0 (11.0-11.0), server next 7.0 "
        "(7.0-7.0), server submit 6.0 (6.0-6.0), submit to next job 23.0 (23.0-23.0); target met in 1 of 1",
    ]


def test_with_one_request_a_job_the_target_is_the_submits_alone() -> None:
    bench = _bench()
    two, one = _round("postgres", 30.0, 18.0), {**_round("postgres", 30.0, 18.0), "one_request": True}
    assert not bench.met_target(two, 20.0) and bench.met_target(one, 20.0)
    assert not bench.met_target({**one, "submit_p95_ms": 20.5}, 20.0)
