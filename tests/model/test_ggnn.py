"""The GGNN network: segment-sum messages equal the per-image definition, and every switch works."""

from __future__ import annotations

import pytest
import torch

from cocotasks.io.errors import CocoTasksError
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
        assert net.visual is None or net.visual[0].in_features == 4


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


def test_class_input_starts_like_a_bias_free_linear_layer() -> None:
    # U(±1/√90): std 1/√270 = 0.0609 (nn.Embedding's N(0, 1) would give 1.0)
    torch.manual_seed(0)
    weight = GGNN(GGNNConfig(), n_outputs=14, feature_dim=6).classes.weight.detach()
    assert float(weight.abs().max()) <= 1 / 90 ** 0.5
    assert float(weight.std()) == pytest.approx(1 / 270 ** 0.5, rel=0.03)


def test_classifier_head_is_dropout_on_phi_then_one_linear_layer() -> None:
    from cocotasks.model.presets import PRESETS

    for name in ("classifier", "joint-classifier", "ranker"):
        net = GGNN(PRESETS[name], n_outputs=1, feature_dim=400)
        assert net.visual is None and net.classes is None and net.head.in_features == 400, name
    with torch.no_grad():
        net.head.weight.fill_(1.0)
        net.head.bias.zero_()
    phi, classes, scores, segments, n = _inputs([1], dim=400)
    phi = torch.ones_like(phi)
    with torch.no_grad():
        assert float(net.eval()(phi, classes, scores, segments, n)[0]) == pytest.approx(400.0)  # Σ φ, none dropped
        torch.manual_seed(0)
        kept = float(net.train()(phi, classes, scores, segments, n)[0]) * 0.75  # Σ of the kept φ (× 1/0.75)
    assert kept == pytest.approx(round(kept), abs=1e-3) and 0.65 * 400 < kept < 0.85 * 400


def test_class_input_classifier_drops_out_h0_before_the_last_layer() -> None:
    from cocotasks.model.presets import PRESETS

    torch.manual_seed(0)
    net = GGNN(PRESETS["joint-classifier-class"], n_outputs=2, feature_dim=6)
    assert net.head.in_features == 128
    phi, classes, scores, segments, n = _inputs([3])
    with torch.no_grad():
        h0 = torch.relu(net.visual(phi)) * torch.relu(net.classes(classes))
        assert torch.allclose(net.eval()(phi, classes, scores, segments, n)[0], net.head(h0), atol=1e-6)
        torch.manual_seed(1)
        trained = net.train()(phi, classes, scores, segments, n)[0]
        torch.manual_seed(1)
        assert torch.allclose(trained, net.head(net.drop.train()(h0)), atol=1e-6)
        assert not torch.allclose(trained, net.head(h0))


def test_box_input_is_linear_4_to_16_then_16_to_hidden() -> None:
    net = GGNN(GGNNConfig(visual_input="box", steps=0, aux_loss=False), n_outputs=1, feature_dim=None).eval()
    first, second = net.visual
    assert (first.in_features, first.out_features, first.bias is not None) == (4, 16, True)
    assert (second.in_features, second.out_features, second.bias is None) == (16, 128, True)
    with torch.no_grad():
        first.weight.zero_()
        first.bias.fill_(1.0)            # code = 16 ones
        second.weight.fill_(1.0)         # W_φ code = 16 everywhere
        net.classes.weight.fill_(0.5)    # ReLU(W_c ĉ) = 0.5 -> h⁰ = 8
        net.head.weight.fill_(1 / 128)
        net.head.bias.zero_()
    boxes = torch.tensor([[0.1, 0.2, 0.3, 0.4]])
    logits, _ = net(boxes, torch.tensor([61]), torch.ones(1), torch.zeros(1, dtype=torch.long), 1)
    assert float(logits.detach()) == pytest.approx(8.0)
