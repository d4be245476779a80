"""Pick best class on hand-made splits: ranking by preferred fraction, the 0.1 threshold, unranked classes."""

from __future__ import annotations

import numpy as np
import pytest

from cocotasks.baselines.pick_best_class import PickBestClass, split_labels
from cocotasks.io.errors import CocoTasksError
from cocotasks.split import SplitData

CHAIR, COUCH, TABLE, CUP = 62, 63, 67, 47


def make_split(images: list[list[tuple[int, int, float]]], member: list[bool] | None = None) -> SplitData:
    """One task; ``images`` = per image a list of (class, label, score)."""
    flat = [(i, *obj) for i, objs in enumerate(images) for obj in objs]
    n = len(flat)
    image_index = np.array([f[0] for f in flat], dtype=np.int64)
    in_task = np.ones(len(images), dtype=bool) if member is None else np.array(member)
    return SplitData(
        tasks=(1,), image_ids=np.arange(100, 100 + len(images)), image_sizes=np.full((len(images), 2), 100.0),
        image_paths=None, image_index=image_index, object_ids=np.arange(n), class_ids=np.array([f[1] for f in flat]),
        boxes_xywh=np.tile([0.0, 0.0, 10.0, 10.0], (n, 1)), boxes=np.tile(np.float32([0, 0, 0.1, 0.1]), (n, 1)),
        scores=np.array([f[3] for f in flat], dtype=np.float32),
        labels=np.array([[f[2]] for f in flat], dtype=np.float32), member=in_task[image_index][:, None],
        feature_rows=np.full(n, -1), features=None)


# chair: 2 of 2 preferred (1.0); couch: 1 of 2 (0.5); table: 1 of 4 (0.25); cup: never preferred.
TRAIN = make_split([
    [(CHAIR, 1, 1.0), (TABLE, 0, 1.0), (CUP, 0, 1.0)],
    [(CHAIR, 1, 1.0), (COUCH, 1, 1.0), (TABLE, 0, 1.0)],
    [(COUCH, 0, 1.0), (TABLE, 1, 1.0), (TABLE, 0, 1.0)],
])


def test_classes_ranked_by_preferred_fraction() -> None:
    model = PickBestClass().fit(TRAIN)
    assert model.class_ranks_[1] == {CHAIR: 0, COUCH: 1, TABLE: 2}
    priors = model.priors_.set_index("coco_category_id")
    assert priors.loc[TABLE, "instances"] == 4 and priors.loc[TABLE, "fraction"] == 0.25
    assert priors.loc[CUP, "fraction"] == 0.0


def test_only_the_best_class_present_is_kept() -> None:
    test = make_split([
        [(TABLE, 0, 1.0), (COUCH, 0, 1.0), (COUCH, 0, 1.0)],  # couch beats table
        [(TABLE, 0, 1.0), (CUP, 0, 1.0)],                    # table; the cup is never ranked
        [(CUP, 0, 1.0)],                                       # nothing kept
    ])
    proba = PickBestClass().fit(TRAIN).predict_scores(test)
    assert proba[:, 0].tolist() == [0, 1, 1, 1, 0, 0]


def test_low_confidence_detections_do_not_count() -> None:
    test = make_split([[(CHAIR, 0, 0.05), (TABLE, 0, 0.1), (TABLE, 0, 0.9)]])
    proba = PickBestClass().fit(TRAIN).predict_scores(test)
    assert proba[:, 0].tolist() == [0, 1, 1]


def test_images_outside_the_task_do_not_count_in_training() -> None:
    train = make_split([[(CUP, 1, 1.0)], [(CHAIR, 1, 1.0)]], member=[False, True])
    assert split_labels(train).to_dict("list") == {"task": [1], "coco_category_id": [CHAIR], "preferred": [1]}
    assert PickBestClass().fit(train).class_ranks_[1] == {CHAIR: 0}


def test_unfitted_and_unknown_tasks_are_errors() -> None:
    with pytest.raises(CocoTasksError, match="not fitted"):
        PickBestClass().predict_scores(TRAIN)
    other = make_split([[(CHAIR, 0, 1.0)]])
    other = SplitData(**{**other.__dict__, "tasks": (7,)})
    with pytest.raises(CocoTasksError, match=r"tasks \[7\]"):
        PickBestClass().fit(TRAIN).predict_scores(other)
