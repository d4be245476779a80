"""Features past one process: shards by image, merged into the file a single process writes."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from cocotasks.io.errors import CocoTasksError
from cocotasks.io.feature_file import FeatureCache
from cocotasks.model import feature_shards, features

SETTINGS = dict(crop_size=32, batch_size=16, workers=0, pretrained=False, progress=False)


def _inputs(world: Path) -> tuple:
    return world / "annotations", world / "images", "MobileNet_V2_Weights.IMAGENET1K_V1"


@pytest.fixture(scope="module")
def single(image_world: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("single") / "features.h5"
    features.extract_features(*_inputs(image_world), out, detections=image_world / "detections_test.json",
                              **SETTINGS)
    return out


def _assert_same_file(merged: Path, single: Path) -> None:
    a, b = FeatureCache(merged), FeatureCache(single)
    assert np.array_equal(a.object_ids, b.object_ids) and np.array_equal(a.detection_ids, b.detection_ids)
    assert np.array_equal(a.detection_boxes, b.detection_boxes) and a.tag == b.tag
    assert np.allclose(a.object_features, b.object_features, atol=1e-5)
    assert np.allclose(a.detection_features, b.detection_features, atol=1e-5)
    assert np.array_equal(a.image_ids, b.image_ids) and np.allclose(a.image_features, b.image_features, atol=1e-5)
    with h5py.File(merged, "r") as m, h5py.File(single, "r") as s:
        assert np.array_equal(m["progress/image_ids"][...], s["progress/image_ids"][...])
        assert m["progress/done"][...].all()
        assert np.array_equal(m["objects/image_ids"][...], s["objects/image_ids"][...])


def test_shards_take_every_nth_image_with_its_objects(image_world: Path) -> None:
    work = features.collect_work(image_world / "annotations", image_world / "images",
                                 image_world / "detections_test.json")
    parts = [feature_shards.shard_work(work, r, 3) for r in range(3)]
    assert [p.image_ids.tolist() for p in parts] == [work.image_ids[r::3].tolist() for r in range(3)]
    assert sorted(sum((p.objects["ann_id"].tolist() for p in parts), [])) == work.objects["ann_id"].tolist()
    for p in parts:
        assert set(p.objects["image_id"]) <= set(p.image_ids) and list(p.objects.index) == list(range(len(p.objects)))
        assert set(p.detections["image_id"]) <= set(p.image_ids)


def test_two_ranks_in_turn_merge_into_the_single_process_file(image_world: Path, single: Path,
                                                              tmp_path: Path) -> None:
    out = tmp_path / "features.h5"
    kwargs = dict(detections=image_world / "detections_test.json", **SETTINGS)
    computed = [feature_shards.extract_features_sharded(*_inputs(image_world), out, rank, 2, lambda: None, **kwargs)
                for rank in (1, 0)]  # rank 1 first: rank 0 merges once both parts exist
    assert sum(computed) == 12 and computed == [6, 6]
    _assert_same_file(out, single)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["features.h5"]
    assert feature_shards.extract_features_sharded(*_inputs(image_world), out, 0, 2, lambda: None, **kwargs) == 0


def test_a_missing_part_or_an_unfinished_single_run_is_refused(image_world: Path, tmp_path: Path,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "features.h5"
    with pytest.raises(CocoTasksError, match=r"part1-of-2.*part file not found"):
        feature_shards.extract_features_sharded(*_inputs(image_world), out, 0, 2, lambda: None, **SETTINGS)
    assert not out.exists() and feature_shards.part_path(out, 0, 2).is_file()

    def stop(*args, **kwargs) -> None:
        raise KeyboardInterrupt

    single = tmp_path / "single.h5"
    monkeypatch.setattr(features, "_write", stop)
    with pytest.raises(KeyboardInterrupt):
        features.extract_features(*_inputs(image_world), single, **SETTINGS)
    with pytest.raises(CocoTasksError, match="incomplete file of a single-process run"):
        feature_shards.extract_features_sharded(*_inputs(image_world), single, 0, 2, lambda: None, **SETTINGS)


@pytest.mark.slow
def test_torchrun_with_two_gloo_processes_equals_one_process(image_world: Path, single: Path, tmp_path: Path) -> None:
    out = tmp_path / "features.h5"
    command = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2",
               str(Path(sys.executable).parent / "cocotasks"), "features",
               "--annotations", str(image_world / "annotations"), "--images", str(image_world / "images"),
               "--out", str(out), "--detections", str(image_world / "detections_test.json"),
               "--weights", "MobileNet_V2_Weights.IMAGENET1K_V1", "--random-weights", "--crop-size", "32",
               "--workers", "0", "--batch-size", "16", "--threads", "1"]
    env = {**os.environ, "GLOO_SOCKET_IFNAME": "lo", "OMP_NUM_THREADS": "1"}
    result = subprocess.run(command, capture_output=True, text=True, env=env, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "merged the parts of 2 processes" in result.stdout
    _assert_same_file(out, single)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["features.h5"]
