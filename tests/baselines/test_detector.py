"""The object-detector baseline: its training targets, its backbone weights, and a real (tiny) training run."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from torchvision.models import MobileNet_V2_Weights

from cocotasks.baselines.detector import TaskDetector, build_detector, detector_images
from cocotasks.evaluate import evaluate_task
from cocotasks.io.errors import CocoTasksError
from cocotasks.split import SplitData, load_split
from cocotasks.weights import weights_path

HAVE_WEIGHTS = weights_path(MobileNet_V2_Weights.IMAGENET1K_V1).is_file()
TINY = {"min_size": 64, "max_size": 96, "pretrained": HAVE_WEIGHTS, "progress": False}


def two_task_split(paths: tuple[Path, ...]) -> SplitData:
    """Image 0 in both tasks (a preferred box for each, one too thin), image 1 only in task 2."""
    boxes = np.array([[10, 20, 30, 40], [0, 0, 0.5, 50], [5, 5, 10, 10], [1, 2, 3, 4]], dtype=np.float64)
    labels = np.array([[1, 0], [1, 1], [0, 1], [1, 1]], dtype=np.float32)
    member = np.array([[True, True], [True, True], [True, True], [False, True]])
    return SplitData(
        tasks=(1, 2), image_ids=np.array([7, 9]), image_sizes=np.full((2, 2), 100.0), image_paths=paths,
        image_index=np.array([0, 0, 0, 1]), object_ids=np.arange(4), class_ids=np.full(4, 62),
        boxes_xywh=boxes, boxes=(boxes / 100).astype(np.float32), scores=np.ones(4, np.float32),
        labels=labels, member=member, feature_rows=np.full(4, -1), features=None)


def test_targets_are_each_tasks_preferred_boxes_as_corners() -> None:
    items = detector_images(two_task_split((Path("a.jpg"), Path("b.jpg"))))
    assert [i.image_id for i in items[1]] == [7] and [i.image_id for i in items[2]] == [7, 9]
    np.testing.assert_array_equal(items[1][0].boxes, [[10, 20, 40, 60]])  # the 0.5-px-wide box is left out
    np.testing.assert_array_equal(items[2][0].boxes, [[5, 5, 15, 15]])
    np.testing.assert_array_equal(items[2][1].boxes, [[1, 2, 4, 6]])


def test_images_are_required() -> None:
    with pytest.raises(CocoTasksError, match="needs the images"):
        detector_images(two_task_split((Path("a.jpg"), Path("b.jpg"))).__class__(
            **{**two_task_split(()).__dict__, "image_paths": None}))


def test_backbone_named_by_weights(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(CocoTasksError, match="not a torchvision weights name"):
        build_detector("NoSuch_Weights.X")
    with pytest.raises(CocoTasksError, match="supported are MobileNet_V2_Weights"):
        build_detector("VGG16_Weights.IMAGENET1K_V1", pretrained=False)
    monkeypatch.setattr(torch.hub, "get_dir", lambda: str(tmp_path))
    with pytest.raises(CocoTasksError, match="setup-weights"):
        build_detector()
    resnet = build_detector("ResNet50_Weights.IMAGENET1K_V1", pretrained=False)
    assert resnet.transform.image_mean == [0.485, 0.456, 0.406]


def test_fit_and_predict_on_the_small_world(small_world: Path) -> None:
    kwargs = {"tasks": [1], "images_dir": small_world / "images"}
    train = load_split(small_world / "annotations", "train", **kwargs)
    test = load_split(small_world / "annotations", "test", **kwargs)
    detector = TaskDetector(iterations=2, **TINY).fit(train)
    assert list(detector.state_dicts_) == [1] and len(detector.losses_[1]) == 2
    results = detector.predict_results(test)[1]
    test_images = set(test.image_ids.tolist())
    assert all(r["category_id"] == 1 and r["image_id"] in test_images and 0 <= r["score"] <= 1 for r in results)
    gt = {"images": [{"id": int(i), "width": 1, "height": 1} for i in test.image_ids],
          "annotations": [], "categories": [{"id": 1, "name": "preferred"}]}
    assert evaluate_task(gt, results) is None  # no preferred object: the AP is undefined, not an error
    with pytest.raises(CocoTasksError, match="not trained for it"):
        detector.predict_results(load_split(small_world / "annotations", "test", tasks=[2],
                                            images_dir=small_world / "images"))


@pytest.mark.slow
def test_training_learns_red_squares(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    paths, boxes = [], []
    for i in range(12):
        image = np.full((96, 128, 3), 40, np.uint8)
        x, y = int(rng.integers(0, 80)), int(rng.integers(0, 50))
        cv2.rectangle(image, (x, y), (x + 40, y + 40), (0, 0, 255), -1)
        cv2.imwrite(str(tmp_path / f"{i}.png"), image)
        paths.append(tmp_path / f"{i}.png")
        boxes.append([x, y, 41, 41])
    n = len(paths)
    xywh = np.array(boxes, dtype=np.float64)
    data = SplitData(
        tasks=(1,), image_ids=np.arange(n), image_sizes=np.tile([128.0, 96.0], (n, 1)), image_paths=tuple(paths),
        image_index=np.arange(n), object_ids=np.arange(n), class_ids=np.full(n, 44), boxes_xywh=xywh,
        boxes=(xywh / [128, 96, 128, 96]).astype(np.float32), scores=np.ones(n, np.float32),
        labels=np.ones((n, 1), np.float32), member=np.ones((n, 1), bool), feature_rows=np.full(n, -1),
        features=None)
    detector = TaskDetector(iterations=40, **{**TINY, "min_size": 96, "max_size": 128}).fit(data)
    losses = detector.losses_[1]
    assert np.mean(losses[-8:]) < 0.6 * np.mean(losses[:4])
    results = detector.predict_results(data)[1]
    assert results and max(r["score"] for r in results) > 0.3
