"""Pick-best-class baseline (paper Table 2): keep only the objects of the image's most often preferred class.

Classes are ranked per task by the fraction of their train instances that are preferred (the class-prior
table of :func:`cocotasks.class_priors.class_priors`). In a test image, among the candidates with
detection score ≥ ``min_score``, the highest-ranked class present wins and its candidates score 1, all
others 0; the final confidence is then the detection score (1 on ground-truth boxes). Every class seen in
the task's train images is ranked, those never preferred (fraction 0) last, so an image holding only
such classes still gets its highest-ranked one (the paper's text); a class absent from the task's train
images has no fraction and is not ranked.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from cocotasks.class_priors import class_priors
from cocotasks.estimator import CandidateScorer
from cocotasks.split import PREFILTER_MIN_SCORE, SplitData


def split_labels(data: SplitData) -> pd.DataFrame:
    """The split's candidates in each task's images as ``task, coco_category_id, preferred`` rows."""
    rows, cols = np.nonzero(data.member)
    return pd.DataFrame({"task": np.asarray(data.tasks, dtype=np.int64)[cols], "coco_category_id": data.class_ids[rows],
                         "preferred": (data.labels[rows, cols] > 0.5).astype(np.int64)})


class PickBestClass(CandidateScorer):
    """Scores 1 for the candidates of the best-ranked class present in their image, 0 otherwise."""

    def __init__(self, min_score: float = PREFILTER_MIN_SCORE) -> None:
        self.min_score = min_score

    def fit(self, train: SplitData) -> PickBestClass:
        """Rank the classes of each task by the fraction of their train instances preferred."""
        self.tasks_ = train.tasks
        self.priors_ = class_priors(split_labels(train))
        self.class_ranks_ = {task: {int(c): rank for rank, c in enumerate(group["coco_category_id"])}
                             for task, group in self.priors_.groupby("task")}
        return self

    def predict_scores(self, data: SplitData) -> np.ndarray:
        """``(n_objects, len(data.tasks))``: 1 where the candidate belongs to its image's winning class."""
        self.require_fitted("class_ranks_", data.tasks)
        out = np.zeros((data.n_objects, len(data.tasks)), dtype=np.float32)
        confident = data.scores >= self.min_score
        for k, task in enumerate(data.tasks):
            ranks = self.class_ranks_.get(task, {})
            rank = np.array([ranks.get(int(c), np.inf) for c in data.class_ids], dtype=np.float64)
            rank[~confident] = np.inf
            best = np.full(data.n_images, np.inf)
            np.minimum.at(best, data.image_index, rank)
            winner = np.isfinite(rank) & (rank == best[data.image_index])
            out[:, k] = winner
        return out
