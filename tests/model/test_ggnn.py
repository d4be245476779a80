"""The GGNN network: segment-sum messages equal the per-image definition, and every switch works."""

from __future__ import annotations

import pytest
import torch

from cocotasks.errors import CocoTasksError
from cocotasks.model.ggnn import GGNN, GGNNConfig, segment_sum


def _inputs(sizes: list[int], dim: int = 6, seed: int = 0) -> tuple:
    g = torch.Generator().manual_seed(seed)
    n = sum(sizes)
    phi = torch.randn(n, dim, generator=g)
    classes = torch.randint(0, 90, (n,), generator=g)
    scores = torch.rand(n, generator=g)
    segments = torch.repeat_interleave(torch.arange(len(sizes)), torch.tensor(sizes))
    return phi, classes, scores, segments, len(sizes)


def test_segment_sum_by_hand() -> None:
    values = torch.tensor([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    assert segment_sum(values, torch.tensor([0, 0, 1]), 2).tolist() == [[4.0, 6.0], [5.0, 6.0]]


def _reference_step(net: GGNN, h: torch.Tensor, d: torch.Tensor) -> torch.Tensor:
    """x_i = Σ_{j≠i} d_j (W_p h_j + b_p) written as the double loop of the paper, one image."""
    x = torch.zeros_like(h)
    for i in range(len(h)):
        for j in range(len(h)):
            if j != i:
                x[i] += d[j] * net.message(h[j])
    return net.gru(x, h)


def test_messages_match_the_per_image_definition() -> None:
    torch.manual_seed(0)
    net = GGNN(GGNNConfig(steps=1, aux_loss=False), n_outputs=3, feature_dim=6).eval()
    phi, classes, scores, segments, n = _inputs([3, 1, 4])
    logits, aux = net(phi, classes, scores, segments, n)
    assert aux is None and logits.shape == (8, 3)
    with torch.no_grad():
        h0 = torch.relu(net.visual(phi)) * torch.relu(net.classes(classes))
        expected = []
        for s in range(n):
            rows = segments == s
            expected.append(net.head(torch.cat([h0[rows], _reference_step(net, h0[rows], scores[rows])], 1)))
    assert torch.allclose(logits, torch.cat(expected), atol=1e-5)


def test_single_object_image_receives_no_message() -> None:
    torch.manual_seed(0)
    net = GGNN(GGNNConfig(steps=1, aux_loss=False), n_outputs=2, feature_dim=6).eval()
    phi, classes, scores, segments, n = _inputs([1])
    with torch.no_grad():
        h0 = torch.relu(net.visual(phi)) * torch.relu(net.classes(classes))
        expected = net.head(torch.cat([h0, net.gru(torch.zeros_like(h0), h0)], 1))
        assert torch.allclose(net(phi, classes, scores, segments, n)[0], expected, atol=1e-6)


def test_batching_images_does_not_change_predictions() -> None:
    torch.manual_seed(0)
    net = GGNN(GGNNConfig(), n_outputs=4, feature_dim=6).eval()
    phi, classes, scores, segments, n = _inputs([2, 5, 3])
    together, _ = net(phi, classes, scores, segments, n)
    alone = [net(phi[segments == s], classes[segments == s], scores[segments == s],
                 torch.zeros(int((segments == s).sum()), dtype=torch.long), 1)[0] for s in range(n)]
    assert torch.allclose(together, torch.cat(alone), atol=1e-5)


def test_weighted_aggregation_uses_detection_scores_only_when_on() -> None:
    phi, classes, scores, segments, n = _inputs([4])
    outputs = {}
    for weighted in (True, False):
        torch.manual_seed(0)
        net = GGNN(GGNNConfig(weighted_aggregation=weighted), n_outputs=2, feature_dim=6).eval()
        outputs[weighted] = (net(phi, classes, scores, segments, n)[0],
                             net(phi, classes, torch.ones(4), segments, n)[0])
    assert not torch.allclose(outputs[True][0], outputs[True][1])
    assert torch.allclose(outputs[False][0], outputs[False][1])
    assert torch.allclose(outputs[True][1], outputs[False][1])


@pytest.mark.parametrize("config, inputs", [
    (GGNNConfig(visual_input="none", aux_loss=False), "none"),
    (GGNNConfig(visual_input="box", aux_loss=False), "box"),
    (GGNNConfig(steps=0, class_input=False, aux_loss=False), "phi"),
    (GGNNConfig(fusion=True), "phi"),
])
def test_every_input_switch_runs(config: GGNNConfig, inputs: str) -> None:
    phi, classes, scores, segments, n = _inputs([2, 3])
    visual = {"phi": phi, "box": torch.rand(5, 4), "none": None}[inputs]
    net = GGNN(config, n_outputs=3, feature_dim=6)
    logits, aux = net(visual, classes, scores, segments, n)
    assert logits.shape == (5, 3) and (aux is None) == (not config.aux_loss)
    if inputs != "phi":
        assert net.visual is None or net.visual.in_features == 4


def test_class_only_model_ignores_appearance() -> None:
    torch.manual_seed(0)
    net = GGNN(GGNNConfig(visual_input="none", aux_loss=False), n_outputs=2, feature_dim=None).eval()
    classes = torch.tensor([3, 3, 7])
    out = net(None, classes, torch.ones(3), torch.zeros(3, dtype=torch.long), 1)[0]
    assert torch.allclose(out[0], out[1])


@pytest.mark.parametrize("kwargs, message", [
    ({"visual_input": "pixels"}, "visual_input"),
    ({"loss": "hinge"}, "loss"),
    ({"visual_input": "none", "class_input": False, "aux_loss": False}, "class input"),
    ({"visual_input": "none"}, "aux_loss"),
    ({"aux_loss": False, "fusion": True}, "fusion"),
])
def test_inconsistent_switches_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(CocoTasksError, match=message):
        GGNNConfig(**kwargs)
    with pytest.raises(CocoTasksError, match="unknown"):
        GGNNConfig.from_dict({"steps": 2, "layers": 3})
