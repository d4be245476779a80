"""The estimator contract every row of Tables 2 and 3 answers to, in scikit-learn's manner.

An estimator takes its hyperparameters in ``__init__`` and stores each under its own name (so
:meth:`TaskEstimator.get_params` can read them back); ``fit(train) -> self`` learns, and what it
learns ends in ``_``; ``predict_results(test)`` gives the per-task COCO results
``{task: [{image_id, category_id: 1, bbox, score}, ...]}`` that ``cocotasks evaluate`` scores.
Estimators that score the split's candidates (the GGNN and its ablations, pick best class) derive
from :class:`CandidateScorer` and implement ``predict_scores``; one that finds its own boxes (the
object detector) implements ``predict_results`` directly.
"""

from __future__ import annotations

import inspect
from typing import Self

import numpy as np

from cocotasks.io.errors import CocoTasksError
from cocotasks.split import SplitData
from cocotasks.task_results import results_by_task


class TaskEstimator:
    """Base of every estimator: ``get_params``; subclasses implement ``fit`` and ``predict_results``."""

    def get_params(self) -> dict[str, object]:
        """The hyperparameters: every ``__init__`` argument by name, with its current value."""
        names = [n for n in inspect.signature(type(self).__init__).parameters if n != "self"]
        return {name: getattr(self, name) for name in names}

    def fit(self, train: SplitData) -> Self:
        """Learn from ``train``; returns the estimator."""
        raise NotImplementedError

    def predict_results(self, test: SplitData) -> dict[int, list[dict]]:
        """Per task of ``test``, its COCO results (``category_id: 1``, score = confidence)."""
        raise NotImplementedError

    def require_fitted(self, learned: str, tasks: tuple[int, ...] = ()) -> None:
        """A one-line error unless ``fit`` has set ``learned`` and learned each of ``tasks`` (``tasks_``)."""
        if not hasattr(self, learned):
            raise CocoTasksError("the estimator is not fitted yet")
        unknown = sorted(set(tasks) - set(self.tasks_))
        if unknown:
            raise CocoTasksError(f"the estimator was not fitted for tasks {unknown}")


class CandidateScorer(TaskEstimator):
    """An estimator that scores the split's candidates; its results are those candidates' boxes.

    ``scores_are_final``: the task score is already the final confidence (the ranker's rank score), so
    the detection score is not multiplied in.
    """

    scores_are_final = False

    def predict_scores(self, test: SplitData) -> np.ndarray:
        """``(n_objects, len(test.tasks))`` task scores of the candidates (detection scores not applied)."""
        raise NotImplementedError

    def predict_results(self, test: SplitData) -> dict[int, list[dict]]:
        """What the task's results file holds (:func:`~cocotasks.task_results.task_results`): the
        candidates of its images scored above 0, score = task score × detection score (or, where
        ``scores_are_final``, the task score), with their masks."""
        return results_by_task(test, self.predict_scores(test), final=self.scores_are_final)
