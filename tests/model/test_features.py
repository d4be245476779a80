"""Feature extraction: the cache file, resuming, refusing mismatched caches, offline weights."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch
from click.testing import CliRunner

from cocotasks.cli import cli
from cocotasks.io.errors import CocoTasksError
from cocotasks.io.feature_file import FeatureCache
from cocotasks.io.jsonio import load_json
from cocotasks.model import backbones, features
from cocotasks.model.backbones import load_backbone
from cocotasks.weights import DEFAULT_WEIGHTS, weights_available

ARGS = ["--weights", DEFAULT_WEIGHTS, "--random-weights", "--crop-size", "32", "--workers", "0",
        "--batch-size", "16"]


def _extract(world: Path, out: Path, **kwargs) -> int:
    return features.extract_features(world / "annotations", world / "images", DEFAULT_WEIGHTS, out,
                                     detections=world / "detections_test.json", crop_size=32, batch_size=16,
                                     workers=0, pretrained=False, progress=False, **kwargs)


@pytest.fixture(scope="module")
def cache(image_world: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("features") / "features.h5"
    result = CliRunner().invoke(cli, ["features", "--annotations", str(image_world / "annotations"),
                                      "--images", str(image_world / "images"), "--out", str(out),
                                      "--detections", str(image_world / "detections_test.json"), *ARGS])
    assert result.exit_code == 0, result.output
    return out


def test_cache_holds_every_annotation_and_detection(image_world: Path, cache: Path) -> None:
    opened = FeatureCache(cache)
    assert opened.tag.backbone == "mobilenet_v2" and opened.tag.weights == "none"
    assert opened.tag.crop_size == 32 and opened.tag.feature_dim == 1280
    ids = {a["id"] for split in ("train", "test") for t in (1, 2, 3)
           for a in load_json(image_world / "annotations" / f"task_{t}_{split}.json")["annotations"]}
    assert set(opened.object_ids) == ids
    assert isinstance(opened.object_features, np.memmap)
    dets = load_json(image_world / "detections_test.json")
    kept = [i for i, d in enumerate(dets) if d["score"] > 0.02]
    assert sorted(opened.detection_ids) == kept
    assert np.abs(opened.object_features).sum(axis=1).min() > 0


def test_vectors_are_the_backbone_of_the_crop(image_world: Path, cache: Path) -> None:
    from cocotasks.model.crops import crop_objects, normalise, read_rgb

    opened = FeatureCache(cache)
    ann = load_json(image_world / "annotations" / "task_1_train.json")["annotations"][0]
    image = read_rgb(str(image_world / "images" / f"{ann['image_id']:012d}.jpg"))
    backbone = load_backbone(DEFAULT_WEIGHTS, pretrained=False)
    with torch.no_grad():
        crops = crop_objects(image, np.array([ann["bbox"]]), 32)
        expected = backbone.module.eval()(normalise(crops, backbone.mean, backbone.std))[0].numpy()
    row = int(np.flatnonzero(opened.object_ids == ann["id"])[0])
    assert np.allclose(opened.object_features[row], expected, atol=1e-4)


def test_each_image_gets_the_backbone_of_the_whole_image(image_world: Path, cache: Path) -> None:
    from cocotasks.model.crops import crop_objects, normalise, read_rgb

    opened = FeatureCache(cache)
    image_ids = {img["id"] for split in ("train", "test") for t in (1, 2, 3)
                 for img in load_json(image_world / "annotations" / f"task_{t}_{split}.json")["images"]}
    assert sorted(opened.image_ids) == sorted(image_ids)
    image_id = int(opened.image_ids[3])
    image = read_rgb(str(image_world / "images" / f"{image_id:012d}.jpg"))
    height, width = image.shape[:2]
    backbone = load_backbone(DEFAULT_WEIGHTS, pretrained=False)
    with torch.no_grad():
        crops = crop_objects(image, np.array([[0, 0, width, height]]), 32)
        expected = backbone.module.eval()(normalise(crops, backbone.mean, backbone.std))[0].numpy()
    assert np.allclose(opened.image_features[3], expected, atol=1e-4)


def test_a_file_without_whole_image_features_is_not_resumed(image_world: Path, cache: Path, tmp_path: Path) -> None:
    old = tmp_path / "old.h5"
    with h5py.File(cache, "r") as source, h5py.File(old, "w") as handle:
        handle.attrs.update(source.attrs)
        for group in ("objects", "detections", "progress"):
            source.copy(source[group], handle, group)
        handle["progress/done"][0] = 0
    with pytest.raises(CocoTasksError, match="images: has no whole-image features"):
        _extract(image_world, old)


def interrupt_after_first_write(monkeypatch: pytest.MonkeyPatch) -> Callable:
    """Make the feature writer raise KeyboardInterrupt on its second call, as a user's Ctrl-C would; returns
    the real writer."""
    real_write, calls = features._write, []

    def interrupt_after_one(*args, **kwargs) -> None:
        if calls:
            raise KeyboardInterrupt
        calls.append(1)
        real_write(*args, **kwargs)

    monkeypatch.setattr(features, "_write", interrupt_after_one)
    return real_write


def test_interrupted_run_resumes_without_recomputing(image_world: Path, cache: Path, tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "f.h5"
    real_write = interrupt_after_first_write(monkeypatch)
    with pytest.raises(KeyboardInterrupt):
        _extract(image_world, out)
    with h5py.File(out, "r") as handle:
        finished = int(handle["progress/done"][...].sum())
    assert 0 < finished < 12
    with pytest.raises(CocoTasksError, match="incomplete"):
        FeatureCache(out)
    monkeypatch.setattr(features, "_write", real_write)
    assert _extract(image_world, out) == 12 - finished
    assert _extract(image_world, out) == 0
    assert np.allclose(FeatureCache(out).object_features, FeatureCache(cache).object_features, atol=1e-5)
    assert np.allclose(FeatureCache(out).image_features, FeatureCache(cache).image_features, atol=1e-5)


def test_a_cache_of_other_settings_is_refused(image_world: Path, cache: Path) -> None:
    result = CliRunner().invoke(cli, ["features", "--annotations", str(image_world / "annotations"),
                                      "--images", str(image_world / "images"), "--out", str(cache),
                                      *ARGS[:-5], "48", *ARGS[-4:]])
    assert isinstance(result.exception, CocoTasksError) and "crop 32px" in str(result.exception)


def test_missing_image_is_a_clear_error(image_world: Path, tmp_path: Path) -> None:
    with pytest.raises(CocoTasksError, match="not found"):
        features.extract_features(image_world / "annotations", tmp_path, DEFAULT_WEIGHTS, tmp_path / "f.h5",
                                  pretrained=False, progress=False)
    assert not (tmp_path / "f.h5").exists()


def test_missing_weights_file_names_the_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(backbones.torch.hub, "get_dir", lambda: str(tmp_path))
    with pytest.raises(CocoTasksError, match=r"checkpoints/resnet101-cd907fc2\.pth not found: place"):
        load_backbone("ResNet101_Weights.IMAGENET1K_V2")
    with pytest.raises(CocoTasksError, match=r"checkpoints/resnet101-63fe2227\.pth not found: place"):
        load_backbone("ResNet101_Weights.IMAGENET1K_V1")
    with pytest.raises(CocoTasksError, match="'VGG16_Weights.IMAGENET1K_V1': supported are MobileNet_V2_Weights"):
        load_backbone("VGG16_Weights.IMAGENET1K_V1")
    with pytest.raises(CocoTasksError, match="'resnet101': not a torchvision weights name"):
        load_backbone("resnet101")


def test_every_architecture_of_the_registry_builds_without_its_classifier() -> None:
    small = torch.zeros(1, 3, 32, 32)
    for name, dim in (("MobileNet_V2_Weights.IMAGENET1K_V2", 1280), ("ResNet50_Weights.IMAGENET1K_V2", 2048)):
        backbone = load_backbone(name, pretrained=False)
        with torch.no_grad():
            assert backbone.module.eval()(small).shape == (1, dim)


@pytest.mark.skipif(not weights_available(), reason="mobilenet_v2 ImageNet weights not installed")
def test_real_imagenet_weights_load_offline() -> None:
    backbone = load_backbone(DEFAULT_WEIGHTS)
    assert backbone.weights == "MobileNet_V2_Weights.IMAGENET1K_V1" and backbone.weights_sha256.startswith("b0353104")
    with torch.no_grad():
        out = backbone.module.eval()(torch.zeros(2, 3, 64, 64))
    assert out.shape == (2, 1280)


def test_detections_are_added_to_a_file_without_recomputing_its_objects(
        image_world: Path, cache: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "f.h5"
    assert features.extract_features(image_world / "annotations", image_world / "images", DEFAULT_WEIGHTS, out,
                                     crop_size=32, batch_size=16, workers=0, pretrained=False, progress=False) == 12
    objects_before = np.array(FeatureCache(out).object_features)
    real_forward, crops_computed = features._forward, []

    def counting(backbone, crops, *args):
        crops_computed.append(len(crops))
        return real_forward(backbone, crops, *args)

    monkeypatch.setattr(features, "_forward", counting)
    dets = load_json(image_world / "detections_test.json")
    kept = [d for d in dets if d["score"] > 0.02]
    with_dets = len({d["image_id"] for d in kept})
    assert _extract(image_world, out) == with_dets
    assert sum(crops_computed) == len(kept)  # the detections' crops only, no object again
    added, full = FeatureCache(out), FeatureCache(cache)
    assert np.array_equal(added.object_features, objects_before)
    rows = added.detection_rows(full.detection_image_ids, full.detection_boxes, "the full file")
    assert np.allclose(added.detection_features[rows], full.detection_features, atol=1e-5)
    # a filtered detections file (other positions, same boxes) needs nothing new
    (tmp_path / "filtered.json").write_text(json.dumps(dets[1::2]))
    crops_computed.clear()
    assert features.extract_features(image_world / "annotations", image_world / "images", DEFAULT_WEIGHTS, out,
                                     detections=tmp_path / "filtered.json", crop_size=32, batch_size=16, workers=0,
                                     pretrained=False, progress=False) == 0
    assert not crops_computed
    from cocotasks.split import load_split

    split = load_split(image_world / "annotations", "test", features=FeatureCache(out),
                       detections=tmp_path / "filtered.json")
    expected = FeatureCache(cache).detection_rows(split.image_ids[split.image_index], split.boxes_xywh, "here")
    assert np.allclose(split.features[split.feature_rows], FeatureCache(cache).detection_features[expected],
                       atol=1e-5)


def test_detections_on_train_images_are_refused(image_world: Path, tmp_path: Path) -> None:
    train = load_json(image_world / "annotations" / "task_1_train.json")["images"][0]["id"]
    dets = load_json(image_world / "detections_test.json")
    (tmp_path / "d.json").write_text(json.dumps([*dets, {**dets[0], "image_id": train}]))
    message = rf"d\.json: \[{len(dets)}\]\.image_id: image {train} is a train image"
    with pytest.raises(CocoTasksError, match=message):
        features.extract_features(image_world / "annotations", image_world / "images", DEFAULT_WEIGHTS,
                                  tmp_path / "f.h5", detections=tmp_path / "d.json", pretrained=False, progress=False)
    result = CliRunner().invoke(cli, ["validate", "--annotations", str(image_world / "annotations"),
                                      "--detections", str(tmp_path / "d.json")])
    assert isinstance(result.exception, CocoTasksError) and "is a train image" in str(result.exception)


def test_an_interrupted_addition_of_detections_resumes(image_world: Path, cache: Path, tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "f.h5"
    features.extract_features(image_world / "annotations", image_world / "images", DEFAULT_WEIGHTS, out,
                              crop_size=32, batch_size=16, workers=0, pretrained=False, progress=False)
    real_write = interrupt_after_first_write(monkeypatch)
    with pytest.raises(KeyboardInterrupt):  # one crop per write: stopped after the first image's detections
        features.extract_features(image_world / "annotations", image_world / "images", DEFAULT_WEIGHTS, out,
                                  detections=image_world / "detections_test.json", crop_size=32, batch_size=1,
                                  workers=0, pretrained=False, progress=False)
    monkeypatch.setattr(features, "_write", real_write)
    with h5py.File(out, "r") as handle:
        pending = int((handle["progress/done"][...] == 0).sum())
    assert pending > 0
    assert _extract(image_world, out) == pending  # the images left of the addition, nothing else
    added, full = FeatureCache(out), FeatureCache(cache)
    rows = added.detection_rows(full.detection_image_ids, full.detection_boxes, "the full file")
    assert np.allclose(added.detection_features[rows], full.detection_features, atol=1e-5)
