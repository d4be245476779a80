"""The two protocols: every switch of ``authors`` (the released code) by hand, and ``paper`` (the text)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from cocotasks.io.errors import CocoTasksError
from cocotasks.model.data import make_batch
from cocotasks.model.ggnn import GGNN, GGNNConfig
from cocotasks.model.ggnn_estimator import GGNNEstimator, largest_image_counts, rank_scores, swapped_boxes
from cocotasks.model.presets import PRESETS, preset
from cocotasks.model.run_config import default_run_document, parse_run_config
from cocotasks.model.train import bce_loss
from cocotasks.split import load_split
from cocotasks.weights import PAPER_WEIGHTS, weights_named
from tests.model.test_ranker import hand_split


def test_the_authors_ranker_ranks_every_detection_by_the_test_sets_largest_count() -> None:
    # image 0 holds 4 detections (one under 0.1), image 1 holds 2: n = 4 for both (the authors' code);
    # rank values are φ[0]. Image 0: ranks 3, 1, 2, 4 -> 1 − (r − 1)/4 = 0.5, 1, 0.75, 0.25; image 1: 1, 0.75
    data = hand_split([[(0, 0.9), (0, 0.3), (0, 0.1), (0, 0.05)], [(0, 0.6), (0, 0.02)]],
                      phi=[0.2, 0.7, 0.5, 0.1, 0.4, 0.3])
    assert largest_image_counts(data).tolist() == [4]
    model, training = preset("ranker", "authors")
    assert model.rank_n == "global"
    ranker = GGNNEstimator(model=model, training=training)
    ranker._build((1,), 2)
    with torch.no_grad():
        ranker.modules_[0].head.weight.copy_(torch.tensor([[1.0, 0.0]]))
        ranker.modules_[0].head.bias.zero_()
    assert ranker.predict_scores(data)[:, 0].tolist() == pytest.approx([0.5, 1.0, 0.75, 0.25, 1.0, 0.75])
    # the paper's: only detections >= 0.1, n per image (3 and 1)
    paper = GGNNEstimator(model=preset("ranker", "paper")[0], training=training)
    paper._build((1,), 2)
    paper.modules_[0].load_state_dict(ranker.modules_[0].state_dict())
    assert paper.predict_scores(data)[:, 0].tolist() == pytest.approx([1 / 3, 1.0, 2 / 3, 0.0, 1.0, 0.0])


def test_global_n_counts_only_the_tasks_own_images() -> None:
    # the image of 3 outside the task's list does not set n: n = 2
    data = hand_split([[(0, 1.0)] * 3, [(0, 1.0)] * 2], member=[False, True])
    assert largest_image_counts(data).tolist() == [2]
    scores = rank_scores(np.array([[0.1], [0.2], [0.3], [0.5], [0.4]]), data.image_index, n=np.array([2.0]))
    assert scores[3:, 0].tolist() == [1.0, 0.5]


def test_the_ranker_schedule_steps_down_each_epoch_under_authors(world: Path) -> None:
    assert preset("ranker", "authors")[1].learning_rates == (1e-4, 1e-5, 1e-6)
    assert preset("ranker", "paper")[1].learning_rates == (1e-4, 1e-4, 1e-4)  # the text: Adam at 1e-4, 3 epochs
    train = load_split(world / "annotations", "train", features=world / "features.h5").select_tasks([1])
    model, training = preset("ranker", "authors")
    seen = []
    GGNNEstimator(model=model, training=training).fit(
        train, callback=lambda est: seen.append(est.optimizers_[0].param_groups[0]["lr"]))
    assert seen == [1e-4, 1e-5, 1e-6]


def test_the_authors_classifier_has_two_logits_and_softmax_cross_entropy() -> None:
    model, _ = preset("classifier", "authors")
    assert model.two_logit and not preset("classifier", "paper")[0].two_logit
    net = GGNN(model, 1, 3)
    assert tuple(net.head.weight.shape) == (2, 3)  # Linear(2048 -> 2) on φ of 2048
    with torch.no_grad():
        net.head.weight.copy_(torch.tensor([[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]]))
        net.head.bias.copy_(torch.tensor([0.5, 0.0]))
    net.eval()
    phi = torch.tensor([[1.0, 1.0, 0.0], [0.0, 0.0, 4.0]])
    logits, aux = net(phi, torch.zeros(2, dtype=torch.long), torch.ones(2), torch.tensor([0, 0]), 1)
    # z = (1.5, 2) and (0.5, 0): the network returns z1 − z0 = 0.5 and −0.5
    assert aux is None and logits[:, 0].tolist() == pytest.approx([0.5, -0.5])
    # softmax p(preferred) = e^2 / (e^1.5 + e^2) = σ(0.5)
    assert torch.sigmoid(logits[0, 0]).item() == pytest.approx(math.exp(2) / (math.exp(1.5) + math.exp(2)))
    # the loss is softmax cross-entropy over the two logits, labels 1 and 0, mean over the image's objects
    labels = torch.tensor([[1.0], [0.0]])
    batch = type("B", (), {"labels": labels, "member": torch.ones(2, 1, dtype=torch.bool),
                           "segments": torch.tensor([0, 0]), "n_images": 1})()
    expected = (-math.log(math.exp(2) / (math.exp(1.5) + math.exp(2)))
                - math.log(math.exp(0.5) / (math.exp(0.5) + 1.0))) / 2
    assert bce_loss(logits, batch, "sum").item() == pytest.approx(expected)
    z = torch.tensor([[1.5, 2.0], [0.5, 0.0]])
    assert F.cross_entropy(z, torch.tensor([1, 0])).item() == pytest.approx(expected)


def test_two_logits_only_on_the_classifier_head() -> None:
    with pytest.raises(CocoTasksError, match="model.two_logit"):
        GGNNConfig(two_logit=True)


def test_the_authors_box_input_swaps_width_and_height() -> None:
    # an image 200 wide, 100 high; box x=20, y=10, w=40, h=30 -> (x/H, y/W, w/H, h/W) = (0.2, 0.05, 0.4, 0.15)
    data = hand_split([[(1, 1.0)]])
    data = replace(data, image_sizes=np.array([[200.0, 100.0]]), boxes_xywh=np.array([[20.0, 10.0, 40.0, 30.0]]),
                   boxes=np.array([[0.1, 0.1, 0.2, 0.3]], np.float32))
    assert swapped_boxes(data).boxes.tolist() == [pytest.approx([0.2, 0.05, 0.4, 0.15])]
    model, training = preset("no-visual-box", "authors")
    assert model.box_normalisation == "swapped" and preset("no-visual-box", "paper")[0].box_normalisation == "image"
    assert GGNNEstimator(model, training)._model_input(data).boxes.tolist() == [pytest.approx([0.2, 0.05, 0.4, 0.15])]
    paper = GGNNEstimator(*preset("no-visual-box", "paper"))
    assert paper._model_input(data).boxes.tolist() == [pytest.approx([0.1, 0.1, 0.2, 0.3])]


def test_the_authors_cap_draws_with_replacement() -> None:
    data = hand_split([[(0, 1.0)] * 5])
    drawn = [make_batch(data, np.array([0]), 4, np.random.default_rng(seed), replace=True).rows.tolist()
             for seed in range(10)]
    assert any(len(set(rows)) < 4 for rows in drawn) and all(len(rows) == 4 for rows in drawn)
    without = [make_batch(data, np.array([0]), 4, np.random.default_rng(seed)).rows.tolist() for seed in range(10)]
    assert all(len(set(rows)) == 4 for rows in without)
    assert preset("proposed", "authors")[1].cap_replacement and not preset("proposed", "paper")[1].cap_replacement


def test_each_protocol_sets_every_row() -> None:
    for name in PRESETS:
        authors, paper = preset(name, "authors"), preset(name, "paper")
        assert authors[0].rank_n == ("global" if name == "ranker" else "image")
        assert authors[0].two_logit == (name == "classifier")
        assert authors[0].box_normalisation == ("swapped" if name == "no-visual-box" else "image")
        assert (paper[0].rank_n, paper[0].two_logit, paper[0].box_normalisation) == ("image", False, "image")
        if name != "ranker":  # one image per step under both (the text and the code); the clip differs
            assert (authors[1].images_per_step, authors[1].clip) == (1, "per-image")
            assert (paper[1].images_per_step, paper[1].clip) == (1, "step")
    with pytest.raises(CocoTasksError, match="protocol: expected one of paper, authors, got 'code'"):
        preset("classifier", "code")


def test_the_run_file_names_the_protocol(tmp_path: Path) -> None:
    document = {"preset": "classifier", "protocol": "authors", "data": {"annotations": "a", "features": "f.h5"}}
    assert parse_run_config(document, tmp_path, "run.toml").model.two_logit
    assert not parse_run_config({**document, "protocol": "paper"}, tmp_path, "run.toml").model.two_logit
    with pytest.raises(CocoTasksError, match=r"run.toml: protocol: expected one of paper, authors"):
        parse_run_config({**document, "protocol": "code"}, tmp_path, "run.toml")
    assert 'protocol = "authors"' in default_run_document("ranker", protocol="authors")


def test_the_papers_backbone_is_resnet101_v1() -> None:
    weights = weights_named(PAPER_WEIGHTS)
    assert PAPER_WEIGHTS == "ResNet101_Weights.IMAGENET1K_V1"
    assert Path(weights.url).name == "resnet101-63fe2227.pth"
    assert weights.meta["_metrics"]["ImageNet-1K"]["acc@1"] == pytest.approx(77.374)
