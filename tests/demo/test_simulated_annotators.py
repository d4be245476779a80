"""Simulated annotators, majority and pairwise agreement (hand-computed)."""

from __future__ import annotations

import math

import numpy as np

from cocotasks.demo.simulated_annotators import Annotator, cast_votes, flip_probability, make_panel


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


def test_unreliable_kinds_take_turns_and_keep_the_careful_rates() -> None:
    panel = make_panel(np.random.default_rng(0), 3, unreliable=3)
    assert [a.kind for a in panel] == ["careful"] * 3 + ["random", "contrarian", "random"]
    assert [a.error_rate for a in panel[:3]] == [a.error_rate for a in make_panel(np.random.default_rng(0), 3)]


def test_random_clicker_and_contrarian_votes() -> None:
    panel = [Annotator("careful", 0.0), Annotator("random", 0.0, "random"), Annotator("contrarian", 0.0, "contrarian")]
    n = 2000
    truth = [k % 3 == 0 for k in range(n)]
    votes = cast_votes(np.random.default_rng(1), panel, 1, list(range(n)), truth, [math.inf] * n, [False] * n)
    assert [votes["careful"][k] for k in range(n)] == [int(t) for t in truth]  # error rate 0: the truth
    assert [votes["contrarian"][k] for k in range(n)] == [int(not t) for t in truth]
    assert 0.45 < sum(votes["random"].values()) / n < 0.55
    agree = sum(votes["random"][k] == int(t) for k, t in enumerate(truth)) / n
    assert 0.45 < agree < 0.55  # the clicker ignores the image
