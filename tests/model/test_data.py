"""SplitData from task files, features and detections; batches with segment ids."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cocotasks.io.errors import CocoTasksError
from cocotasks.io.feature_file import FeatureCache, FeatureTag, write_feature_file
from cocotasks.io.jsonio import load_json
from cocotasks.model.data import iter_batches, make_batch
from cocotasks.split import load_split


def test_ground_truth_split_matches_the_task_files(world: Path) -> None:
    data = load_split(world / "annotations", "train", features=world / "features.h5")
    assert data.tasks == (1, 2, 3) and data.source == "gt"
    assert (np.diff(data.image_index) >= 0).all()
    task1 = load_json(world / "annotations" / "task_1_train.json")
    preferred = {a["id"] for a in task1["annotations"] if a["category_id"] == 1}
    col = data.task_column(1)
    assert set(data.object_ids[data.labels[:, col] == 1]) == preferred
    in_task1 = {img["id"] for img in task1["images"]}
    assert set(data.image_ids[data.image_index[data.member[:, col]]]) == in_task1
    assert (data.scores == 1).all()
    # normalised boxes: pixel box over the image size
    k = 5
    w, h = data.image_sizes[data.image_index[k]]
    assert data.boxes[k] == pytest.approx(data.boxes_xywh[k] / [w, h, w, h])
    cache = FeatureCache(world / "features.h5")
    row = int(np.flatnonzero(cache.object_ids == data.object_ids[k])[0])
    assert np.array_equal(data.features[data.feature_rows[k]], cache.object_features[row])


def test_each_image_keeps_its_whole_image_vector_through_selection_and_batches(world: Path) -> None:
    cache = FeatureCache(world / "features.h5")
    data = load_split(world / "annotations", "train", features=cache)
    data = data.select_images(np.arange(data.n_images) % 3 == 1)
    expected = cache.image_features[[int(np.flatnonzero(cache.image_ids == i)[0]) for i in data.image_ids]]
    assert np.array_equal(data.image_features[data.image_feature_rows], expected)
    batch = make_batch(data, np.array([5, 2]))
    assert np.array_equal(batch.image_phi.numpy(), expected[[5, 2]].astype(np.float32))


def test_detections_are_filtered_and_ranked(world: Path) -> None:
    data = load_split(world / "annotations", "test", features=world / "features.h5",
                      detections=world / "detections_test.json", top_k=3)
    raw = load_json(world / "detections_test.json")
    assert data.source == "detections" and (data.scores > 0.02).all()
    assert np.bincount(data.image_index).max() <= 3
    assert (data.labels == 0).all()
    for k in range(data.n_objects):
        det = raw[data.object_ids[k]]
        assert det["image_id"] == data.image_ids[data.image_index[k]] and det["category_id"] == data.class_ids[k]
    image0 = data.scores[data.image_index == 0]
    assert (np.diff(image0) <= 0).all()


def test_missing_feature_vectors_are_an_error(world: Path, tmp_path: Path) -> None:
    cache = FeatureCache(world / "features.h5")
    first_train = load_json(world / "annotations" / "task_1_train.json")["annotations"][0]["id"]
    keep = cache.object_ids != first_train
    write_feature_file(tmp_path / "partial.h5", cache.tag, cache.object_ids[keep], cache.object_ids[keep],
                       cache.object_features[keep])
    with pytest.raises(CocoTasksError, match="have no vector"):
        load_split(world / "annotations", "train", features=tmp_path / "partial.h5")
    with pytest.raises(CocoTasksError, match="no detections features"):
        load_split(world / "annotations", "test", features=tmp_path / "partial.h5",
                   detections=world / "detections_test.json")


def test_feature_file_tag_and_shape_are_checked(world: Path, tmp_path: Path) -> None:
    tag = FeatureTag("synthetic", "none", "0" * 64, 32, 4)
    write_feature_file(tmp_path / "f.h5", tag, np.array([1]), np.array([1]), np.zeros((1, 3)))
    with pytest.raises(CocoTasksError, match=r"objects/features: expected shape \(1, 4\)"):
        FeatureCache(tmp_path / "f.h5")
    with pytest.raises(CocoTasksError, match="expects"):
        FeatureCache(world / "features.h5").check_tag(tag, "the checkpoint")


def test_batches_cover_every_object_once_with_segment_ids(world: Path) -> None:
    data = load_split(world / "annotations", "train", features=world / "features.h5")
    rows = []
    for batch in iter_batches(data, images_per_batch=7, shuffle=True, seed=3):
        assert batch.n_images <= 7
        segs = batch.segments.numpy()
        assert (np.diff(segs) >= 0).all() and segs.max() == batch.n_images - 1
        images = data.image_index[batch.rows.numpy()]
        assert all(len(set(images[segs == s])) == 1 for s in range(batch.n_images))
        assert np.array_equal(batch.phi.numpy(), data.features[data.feature_rows[batch.rows.numpy()]])
        rows.append(batch.rows.numpy())
    assert np.array_equal(np.sort(np.concatenate(rows)), np.arange(data.n_objects))


def test_object_cap_samples_without_duplicates(world: Path) -> None:
    data = load_split(world / "annotations", "train", features=world / "features.h5")
    big = int(np.argmax(np.bincount(data.image_index)))
    n = int((data.image_index == big).sum())
    batch = make_batch(data, np.array([big, 0]), max_objects_per_image=n - 2, rng=np.random.default_rng(0))
    rows = batch.rows.numpy()
    assert (batch.segments.numpy() == 0).sum() == n - 2
    assert len(set(rows)) == len(rows)


def test_select_tasks_keeps_only_their_images(world: Path) -> None:
    data = load_split(world / "annotations", "train", features=world / "features.h5")
    only2 = data.select_tasks([2])
    assert only2.tasks == (2,) and only2.member.shape[1] == 1
    assert only2.member.any(axis=1).all()
    assert set(only2.object_ids) == set(data.object_ids[data.member[:, data.task_column(2)]])
