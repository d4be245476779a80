"""What a results file holds: the task's candidates scored above 0, their confidence, their masks."""

import numpy as np
import pandas as pd
from pycocotools import mask as mask_utils

from cocotasks.split import DetectionFile, SplitData, compressed_rle
from cocotasks.task_results import results_by_task


def three_candidates(object_ids: list[int], detections: DetectionFile | None = None) -> SplitData:
    """Three candidates of task 1 on images 10, 10, 11; the second's image is not in the task's list."""
    n = len(object_ids)
    return SplitData(
        tasks=(1,), image_ids=np.array([10, 11]), image_sizes=np.full((2, 2), 20.0), image_paths=None,
        image_index=np.array([0, 0, 1]), object_ids=np.array(object_ids), class_ids=np.full(n, 44),
        boxes_xywh=np.array([[0.0, 0, 4, 4], [5, 5, 4, 4], [1, 1, 2, 2]]), boxes=np.zeros((n, 4), np.float32),
        scores=np.array([0.9, 0.8, 0.7], np.float32), labels=np.zeros((n, 1), np.float32),
        member=np.array([[True], [False], [True]]), feature_rows=np.arange(n), features=None, source="detections",
        detections=detections)


def test_detections_pass_their_own_segmentation_through():
    rle = {"size": [20, 20], "counts": "0`01"}
    polygon = [[1.0, 1.0, 3.0, 1.0, 3.0, 3.0]]
    entries = [{"image_id": 10, "category_id": 44, "bbox": [0, 0, 4, 4], "score": 0.9, "segmentation": rle},
               {"image_id": 10, "category_id": 44, "bbox": [9, 9, 1, 1], "score": 0.1},
               {"image_id": 10, "category_id": 44, "bbox": [5, 5, 4, 4], "score": 0.8},
               {"image_id": 11, "category_id": 44, "bbox": [1, 1, 2, 2], "score": 0.7, "segmentation": polygon}]
    data = three_candidates([0, 2, 3], DetectionFile("d.json", entries, pd.DataFrame()))  # the 2nd fell below 0.02
    assert data.masks == [rle, None, polygon]
    results = results_by_task(data, np.array([[0.5], [0.5], [0.5]]))[1]
    assert [(r["bbox"], r.get("segmentation")) for r in results] == [([0.0, 0, 4, 4], rle), ([1.0, 1, 2, 2], polygon)]


def test_without_any_mask_results_carry_none():
    results = results_by_task(three_candidates([0, 1, 2]), np.array([[0.5], [0.5], [0.5]]))[1]
    assert all("segmentation" not in r for r in results)


def test_candidates_scored_zero_are_left_out():
    """Confidence = task score x detection score (0.5 x 0.9 = 0.45, 0.25 x 0.7 = 0.175); a candidate whose
    task score is 0 (a losing class, a detection under the ranker's 0.1) is not a result at all."""
    data = three_candidates([0, 1, 2])
    results = results_by_task(data, np.array([[0.5], [0.3], [0.25]]))[1]
    assert [(r["image_id"], r["score"]) for r in results] == [(10, 0.5 * np.float32(0.9)), (11, 0.25 * np.float32(0.7))]
    assert [r["image_id"] for r in results_by_task(data, np.array([[0.0], [0.3], [0.25]]))[1]] == [11]
    final = results_by_task(data, np.array([[1.0], [0.5], [0.0]]), final=True)[1]
    assert [(r["image_id"], r["score"]) for r in final] == [(10, 1.0)]


def test_polygons_become_compressed_rle_of_the_same_mask():
    polygon = [[2.0, 2.0, 10.0, 2.0, 10.0, 6.0, 2.0, 6.0], [12.0, 12.0, 16.0, 12.0, 16.0, 16.0, 12.0, 16.0]]
    rle = compressed_rle(polygon, 20, 30)
    assert isinstance(rle["counts"], str) and rle["size"] == [20, 30]
    expected = mask_utils.merge(mask_utils.frPyObjects(polygon, 20, 30))
    assert np.array_equal(mask_utils.decode(rle), mask_utils.decode(expected))
    assert mask_utils.area(rle) == 8 * 4 + 4 * 4
