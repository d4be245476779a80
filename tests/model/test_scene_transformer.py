"""The scene transformer: attention within each image only, batching exact, the score bias, its switches."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from cocotasks.io.errors import CocoTasksError
from cocotasks.io.feature_file import FeatureCache, write_feature_file
from cocotasks.model import GGNNEstimator, preset
from cocotasks.model.context_analysis import scene_context
from cocotasks.model.ggnn import GGNNConfig
from cocotasks.model.networks import network
from cocotasks.model.scene_transformer import SceneTransformer, padded
from cocotasks.split import load_split

TRANSFORMER = GGNNConfig(context="transformer", box_input=True, aux_loss=False)


def _inputs(sizes: list[int], dim: int = 6, seed: int = 0) -> tuple:
    g = torch.Generator().manual_seed(seed)
    n = sum(sizes)
    phi = torch.randn(n, dim, generator=g)
    classes = torch.randint(0, 90, (n,), generator=g)
    scores = torch.rand(n, generator=g) * 0.9 + 0.1
    segments = torch.repeat_interleave(torch.arange(len(sizes)), torch.tensor(sizes))
    boxes = torch.rand(n, 4, generator=g)
    return phi, classes, scores, segments, len(sizes), boxes


def _images(n_images: int, dim: int = 6) -> torch.Tensor:
    """Whole-image features, one row per image."""
    return torch.randn(n_images, dim, generator=torch.Generator().manual_seed(1))


def _net(config: GGNNConfig = TRANSFORMER) -> SceneTransformer:
    torch.manual_seed(0)
    return network(config, n_outputs=3, feature_dim=6).eval()


def test_padding_puts_each_image_in_its_row() -> None:
    values = torch.tensor([[1.0], [2.0], [3.0], [4.0]])
    out, slot = padded(values, torch.tensor([0, 0, 0, 1]), 2)
    assert out[..., 0].tolist() == [[1.0, 2.0, 3.0], [4.0, 0.0, 0.0]] and slot.tolist() == [0, 1, 2, 0]
    out, slot = padded(values, torch.tensor([0, 0, 0, 1]), 2, lead=1)
    assert out[..., 0].tolist() == [[0.0, 1.0, 2.0, 3.0], [0.0, 4.0, 0.0, 0.0]] and slot.tolist() == [1, 2, 3, 1]


@pytest.mark.parametrize("image_token", [False, True])
def test_a_batch_of_images_gives_what_each_image_gives_alone(image_token: bool) -> None:
    net = _net(replace(TRANSFORMER, image_token=image_token))
    phi, classes, scores, segments, n, boxes = _inputs([3, 1, 5, 2])
    images = _images(n)
    with torch.no_grad():
        together = net(phi, classes, scores, segments, n, boxes, images)[0]
        alone = [net(phi[m], classes[m], scores[m], torch.zeros(int(m.sum()), dtype=torch.long), 1, boxes[m],
                     images[s:s + 1])[0] for s, m in enumerate(segments == s for s in range(n))]
    assert torch.allclose(together, torch.cat(alone), atol=1e-5)


def test_the_image_token_is_attended_to_as_a_key_of_its_own_image() -> None:
    """One layer, one head, one object: the object attends to itself and to its image's token, softmax over two."""
    net = _net(replace(TRANSFORMER, layers=1, heads=1, box_input=False, image_token=True))
    layer = net.layers[0]
    phi, classes, scores, segments, n, boxes = _inputs([1])
    images = _images(1)
    with torch.no_grad():
        h0 = torch.relu(net.visual(phi)) * torch.relu(net.classes(classes))
        tokens = torch.cat([torch.relu(net.image(images)), h0])
        q, k, v = layer.qkv(layer.norm1(tokens)).chunk(3, dim=1)
        logits = q[1:] @ k.T / math.sqrt(q.shape[1]) + torch.log(torch.cat([torch.ones(1), scores]))
        x = h0 + layer.out(torch.softmax(logits, dim=1) @ v)
        expected = net.norm(x + layer.ff(layer.norm2(x)))
        assert torch.allclose(net.node_states(phi, classes, scores, segments, n, boxes, images)[1], expected,
                              atol=1e-5)


def test_an_object_of_another_image_changes_nothing() -> None:
    net = _net()
    phi, classes, scores, segments, n, boxes = _inputs([3, 4])
    changed = phi.clone()
    changed[5] += 10.0
    with torch.no_grad():
        before, after = net(phi, classes, scores, segments, n, boxes)[0], net(changed, classes, scores, segments, n,
                                                                              boxes)[0]
    assert torch.equal(before[:3], after[:3]) and not torch.allclose(before[3:], after[3:])


def test_the_score_bias_is_log_d_on_each_key() -> None:
    """Two objects of one image: attention weights softmax(q·k/√d + log d_j) = d_j e^(q·k/√d) / Σ."""
    torch.manual_seed(0)
    net = _net(replace(TRANSFORMER, layers=1, heads=1, box_input=False))
    layer = net.layers[0]
    phi, classes, _, segments, n, boxes = _inputs([2])
    scores = torch.tensor([1.0, 0.25])
    with torch.no_grad():
        h0 = torch.relu(net.visual(phi)) * torch.relu(net.classes(classes))
        q, k, v = layer.qkv(layer.norm1(h0)).chunk(3, dim=1)
        logits = q @ k.T / math.sqrt(q.shape[1])
        weights = torch.exp(logits) * scores
        weights = weights / weights.sum(1, keepdim=True)
        x = h0 + layer.out(weights @ v)
        expected = net.norm(x + layer.ff(layer.norm2(x)))
        assert torch.allclose(net.node_states(phi, classes, scores, segments, n, boxes)[1], expected, atol=1e-5)
        # without the bias both keys count as equals
        plain = _net(replace(TRANSFORMER, layers=1, heads=1, box_input=False, weighted_aggregation=False))
        plain.load_state_dict(net.state_dict())
        assert not torch.allclose(plain.node_states(phi, classes, scores, segments, n, boxes)[1], expected, atol=1e-3)


def test_the_box_enters_the_tokens_only_with_box_input() -> None:
    phi, classes, scores, segments, n, boxes = _inputs([3])
    for box_input in (True, False):
        net = _net(replace(TRANSFORMER, box_input=box_input))
        with torch.no_grad():
            a = net(phi, classes, scores, segments, n, boxes)[0]
            b = net(phi, classes, scores, segments, n, boxes + 0.5)[0]
        assert torch.allclose(a, b) is (not box_input)


@pytest.mark.parametrize("kwargs, message", [
    ({"context": "lstm"}, "model.context"),
    ({"context": "transformer", "heads": 5}, "heads"),
    ({"context": "transformer", "layers": 0}, "layers"),
    ({"box_input": True, "visual_input": "box", "aux_loss": False}, "box_input"),
    ({"image_token": True}, "image_token"),
    ({"context": "transformer", "image_token": True, "visual_input": "none", "aux_loss": False}, "image_token"),
])
def test_inconsistent_transformer_settings_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(CocoTasksError, match=message):
        GGNNConfig(**kwargs)


def test_the_presets_name_the_transformer_with_the_proposed_heads() -> None:
    model, _ = preset("scene-transformer")
    fused, _ = preset("scene-transformer-fusion")
    assert model.context == fused.context == "transformer" and model.box_input and model.aux_loss
    assert model.image_token and fused.image_token and model.layers == 2 and model.heads == 4
    assert not model.fusion and fused.fusion and model.propagates


def _fitted(world: Path, image_token: bool) -> GGNNEstimator:
    model = replace(preset("scene-transformer")[0], image_token=image_token)
    training = replace(preset("scene-transformer")[1], epochs=1, learning_rates=(0.01,), images_per_step=8)
    return GGNNEstimator(model, training, seed=0).fit(load_split(world / "annotations", "train",
                                                                 features=world / "features.h5"))


@pytest.mark.parametrize("image_token", [False, True])
def test_predictions_read_the_whole_image_feature_only_with_the_token(world: Path, image_token: bool) -> None:
    estimator = _fitted(world, image_token)
    for source in (None, world / "detections_test.json"):
        test = load_split(world / "annotations", "test", features=world / "features.h5", detections=source)
        assert test.image_features is not None
        other = replace(test, image_features=test.image_features + 1.0)
        changed = ~np.isclose(estimator.predict_scores(test), estimator.predict_scores(other), atol=1e-6)
        assert changed.mean() > 0.5 if image_token else not changed.any()


def test_the_token_needs_a_file_with_whole_image_features(world: Path, tmp_path: Path) -> None:
    cache = FeatureCache(world / "features.h5")
    write_feature_file(tmp_path / "old.h5", cache.tag, cache.object_ids, cache.object_ids, cache.object_features)
    data = load_split(world / "annotations", "train", features=tmp_path / "old.h5")
    assert data.image_features is None
    estimator = GGNNEstimator(replace(preset("scene-transformer")[0], image_token=True), seed=0)
    with pytest.raises(CocoTasksError, match="image_token needs cached whole-image features"):
        estimator.fit(data)


@pytest.mark.slow
def test_it_learns_the_scene_and_the_context_analysis_reads_it(tmp_path: Path) -> None:
    from cocotasks.demo.world import generate_world

    world = generate_world(tmp_path / "world", images=600, seed=0, progress=False)
    annotations = world / "annotations"
    model = GGNNConfig(context="transformer", visual_input="box", aux_loss=False)
    training = replace(preset("scene-transformer")[1], epochs=6, learning_rates=(0.05,) * 6, images_per_step=8)
    estimator = GGNNEstimator(model, training, seed=0).fit(load_split(annotations, "train"))
    test = load_split(annotations, "test")
    h0, hT = estimator.node_states(test)
    assert h0.shape == hT.shape == (test.n_objects, 128) and not np.allclose(h0, hT)
    table = scene_context(estimator, test)
    assert (table["accuracy_hT"] > table["accuracy_h0"]).mean() >= 0.8
