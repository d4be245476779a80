"""The row registry: names, paper figures, table membership and the estimator each row builds."""

from __future__ import annotations

import pytest

from cocotasks.baselines.detector import TaskDetector
from cocotasks.baselines.pick_best_class import PickBestClass
from cocotasks.baselines.rows import ROWS, TABLE2_ROWS, TABLE3_ROWS, EstimatorOptions, make_estimator, parse_rows
from cocotasks.estimator import TaskEstimator
from cocotasks.io.errors import CocoTasksError
from cocotasks.model.ggnn_estimator import GGNNEstimator


def test_every_row_of_the_paper_with_its_figures() -> None:
    assert list(ROWS) == ["detector", "pick-best-class", "ranker", "classifier", "joint-classifier",
                          "joint-classifier-class", "joint-ggnn-class", "weighted-aggregation", "proposed",
                          "proposed-fusion", "no-visual", "no-visual-box", "scene-transformer",
                          "scene-transformer-fusion"]
    assert ROWS["detector"].paper == {"detections": 0.206}
    assert ROWS["proposed-fusion"].paper == {"gt": 0.742, "detections": 0.326}
    assert ROWS["weighted-aggregation"].settings == ("detections",)
    assert ROWS["scene-transformer"].paper == {} and ROWS["scene-transformer"].settings == ("gt", "detections")
    assert set(TABLE2_ROWS) | set(TABLE3_ROWS) == set(ROWS)


def test_estimators_answer_to_the_contract() -> None:
    options = EstimatorOptions(detector={"iterations": 3})
    for name in ROWS:
        estimator = make_estimator(name, seed=2, options=options)
        assert isinstance(estimator, TaskEstimator)
        assert type(estimator).fit is not TaskEstimator.fit
        assert type(estimator).predict_results is not TaskEstimator.predict_results
    assert isinstance(make_estimator("detector", 2, options), TaskDetector)
    assert make_estimator("detector", 2, options).iterations == 3
    assert isinstance(make_estimator("pick-best-class", 0), PickBestClass)
    ranker = make_estimator("ranker", 1)
    assert isinstance(ranker, GGNNEstimator) and ranker.seed == 1
    assert ranker.model.loss == "pairwise" and not ranker.model.joint and ranker.training.optimizer == "adam"
    assert make_estimator("proposed-fusion", 0).model.fusion


def test_row_names_are_checked() -> None:
    assert parse_rows(None) == list(ROWS)
    assert parse_rows(" ranker, classifier,ranker ") == ["ranker", "classifier"]
    with pytest.raises(CocoTasksError, match=r"unknown row\(s\) ggnn, x; valid rows: detector, "):
        parse_rows("ggnn,classifier,x")


def test_training_overrides_apply_to_every_learned_row() -> None:
    options = EstimatorOptions(training={"images_per_step": 8})
    assert make_estimator("joint-ggnn-class", 0, options).training.images_per_step == 8
    ranker = make_estimator("ranker", 0, options).training
    assert ranker.images_per_step == 8 and ranker.optimizer == "adam"  # the rest of the preset stays
    with pytest.raises(CocoTasksError, match="unknown setting"):
        make_estimator("classifier", 0, EstimatorOptions(training={"batch": 8}))
