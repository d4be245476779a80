"""The estimator contract: hyperparameters read back by get_params, candidates' scores turned into results."""

from __future__ import annotations

import numpy as np
import pytest

from cocotasks.estimator import CandidateScorer
from cocotasks.io.errors import CocoTasksError
from cocotasks.split import SplitData


class Constant(CandidateScorer):
    """Scores every candidate ``value`` for every task."""

    def __init__(self, value: float = 0.5, tag: str = "x") -> None:
        self.value = value
        self.tag = tag

    def fit(self, train: SplitData) -> Constant:
        self.fitted_ = True
        return self

    def predict_scores(self, test: SplitData) -> np.ndarray:
        return np.full((test.n_objects, len(test.tasks)), self.value, dtype=np.float32)


def two_images() -> SplitData:
    """Image 10 (objects 1, 2; in tasks 1 and 2), image 11 (object 3; in task 2 only); detection scores."""
    image_index = np.array([0, 0, 1])
    member = np.array([[True, True], [False, True]])[image_index]
    return SplitData(
        tasks=(1, 2), image_ids=np.array([10, 11]), image_sizes=np.full((2, 2), 100.0), image_paths=None,
        image_index=image_index, object_ids=np.array([1, 2, 3]), class_ids=np.array([62, 47, 62]),
        boxes_xywh=np.array([[0.0, 0, 10, 10], [5, 5, 20, 10], [1, 2, 3, 4]]),
        boxes=np.zeros((3, 4), dtype=np.float32), scores=np.array([1.0, 0.5, 0.25], dtype=np.float32),
        labels=np.zeros((3, 2), dtype=np.float32), member=member, feature_rows=np.full(3, -1), features=None)


def test_get_params_reads_the_init_arguments_back() -> None:
    estimator = Constant(0.25, tag="y").fit(two_images())
    assert estimator.get_params() == {"value": 0.25, "tag": "y"}  # learned state (fitted_) is not a parameter


def test_results_are_the_task_members_scored_times_detection_score() -> None:
    results = Constant(0.5).predict_results(two_images())
    assert results[1] == [{"image_id": 10, "category_id": 1, "bbox": [0.0, 0.0, 10.0, 10.0], "score": 0.5},
                          {"image_id": 10, "category_id": 1, "bbox": [5.0, 5.0, 20.0, 10.0], "score": 0.25}]
    assert [(r["image_id"], r["score"]) for r in results[2]] == [(10, 0.5), (10, 0.25), (11, 0.125)]


def test_non_finite_scores_are_refused() -> None:
    with pytest.raises(CocoTasksError, match="NaN or infinite"):
        Constant(float("nan")).predict_results(two_images())


def test_require_fitted_names_what_fit_has_not_learned() -> None:
    est = Constant()
    with pytest.raises(CocoTasksError, match="not fitted yet"):
        est.require_fitted("fitted_", (1,))
    est.fit(two_images())
    est.tasks_ = (1, 2)
    est.require_fitted("fitted_", (2, 1))
    with pytest.raises(CocoTasksError, match=r"not fitted for tasks \[3, 5\]"):
        est.require_fitted("fitted_", (5, 1, 3))
