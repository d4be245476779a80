"""Simulated annotators, majority and pairwise agreement (hand-computed)."""

from __future__ import annotations

import math

import numpy as np

from cocotasks.demo.panel import Annotator, cast_votes, flip_probability, make_panel


def test_panel_error_rates_and_flips() -> None:
    panel = make_panel(np.random.default_rng(0), 5)
    assert [a.name for a in panel] == [f"annotator_{k}" for k in range(1, 6)]
    assert len({a.error_rate for a in panel}) == 5
    assert all(0.01 <= a.error_rate <= 0.07 for a in panel)
    worker = Annotator("x", 0.05)
    assert flip_probability(worker, 1, 0.0, distractor=True) == 0.0
    assert flip_probability(worker, 1, math.inf, distractor=False) < flip_probability(worker, 1, 1.0, distractor=False)
    assert flip_probability(worker, 1, 0.0, distractor=False) > flip_probability(worker, 1, 1.0, distractor=False)


def test_cast_votes_shape_and_determinism() -> None:
    panel = [Annotator("a", 0.05), Annotator("b", 0.05), Annotator("c", 0.05)]
    args = (panel, 1, [5, 6, 7], [True, False, False], [1.0, 1.0, 0.3], [False, False, True])
    first = cast_votes(np.random.default_rng(3), *args)
    assert first == cast_votes(np.random.default_rng(3), *args)
    assert set(first) == {"a", "b", "c"}
    assert all(set(v) == {5, 6, 7} and set(v.values()) <= {0, 1} for v in first.values())
    assert all(v[7] == 0 for v in first.values())  # a distractor is never picked
