"""Gradient clipping: what the default step clip bounds, and the exact per-image clip, by hand."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

from cocotasks.io.errors import CocoTasksError
from cocotasks.model.clipping import image_batches, per_image_clipped_backward
from cocotasks.model.data import Batch
from cocotasks.model.ggnn_estimator import GGNNEstimator
from cocotasks.model.presets import preset
from cocotasks.model.train import TrainConfig, clip_threshold
from cocotasks.split import load_split
from tests.model.test_ranker import hand_split


def two_images(phi: list[float]) -> Batch:
    """Image 0 holds the first object, image 1 the others; φ is one number per object."""
    n = len(phi)
    return Batch(rows=torch.arange(n), segments=torch.tensor([0] + [1] * (n - 1)), n_images=2,
                 classes=torch.zeros(n, dtype=torch.long), boxes=torch.zeros(n, 4), scores=torch.ones(n),
                 labels=torch.zeros(n, 1), member=torch.ones(n, 1, dtype=torch.bool),
                 phi=torch.tensor(phi).unsqueeze(1))


def linear_loss(module: nn.Linear, batch: Batch) -> torch.Tensor:
    """loss = Σ w·φ over the batch: an image's gradient is the sum of its φ."""
    return module(batch.phi).sum()


def test_image_batches_cut_the_step_into_its_images() -> None:
    first, second = image_batches(two_images([30.0, 1.0, 2.0]))
    assert first.n_images == 1 and first.segments.tolist() == [0] and first.phi.flatten().tolist() == [30.0]
    assert second.n_images == 1 and second.segments.tolist() == [0, 0] and second.phi.flatten().tolist() == [1.0, 2.0]
    batch = replace(two_images([30.0, 1.0, 2.0]), image_phi=torch.tensor([[7.0], [8.0]]))
    assert [one.image_phi.flatten().tolist() for one in image_batches(batch)] == [[7.0], [8.0]]


def test_per_image_clip_by_hand() -> None:
    # image 0: gradient 30 -> clipped to 15; image 1: 1 + 2 = 3 stays; summed 18, averaged 9
    module = nn.Linear(1, 1, bias=False)
    batch = two_images([30.0, 1.0, 2.0])
    per_image_clipped_backward(module, batch, lambda b: linear_loss(module, b), 15.0, "sum")
    assert float(module.weight.grad) == pytest.approx(18.0, rel=1e-5)
    per_image_clipped_backward(module, batch, lambda b: linear_loss(module, b), 15.0, "mean")
    assert float(module.weight.grad) == pytest.approx(9.0, rel=1e-5)
    # the default step clip bounds the summed gradient 33 at 15 x 2 = 30: image 0 passes 27 of its 30
    module.weight.grad = None
    linear_loss(module, batch).backward()
    nn.utils.clip_grad_norm_(module.parameters(), clip_threshold(TrainConfig(), batch.n_images))
    assert float(module.weight.grad) == pytest.approx(30.0, rel=1e-5)


def test_per_image_clip_is_on_the_norm_over_all_parameters_by_hand() -> None:
    # loss = a·φ₀ + b·φ₁: image 0 (φ = (3, 4)) has gradient (3, 4), norm 5 -> clipped at 2.5 to (1.5, 2);
    # image 1 (φ = (0.5, 0), (0.5, 1)) has (1, 1), norm √2, kept: summed (2.5, 3), averaged (1.25, 1.5).
    # (Clipping each parameter on its own would give (2.5, 2.5) + (1, 1).)
    module = nn.ModuleDict({"a": nn.Linear(1, 1, bias=False), "b": nn.Linear(1, 1, bias=False)})
    batch = replace(two_images([0.0, 0.0, 0.0]), phi=torch.tensor([[3.0, 4.0], [0.5, 0.0], [0.5, 1.0]]))

    def loss(one: Batch) -> torch.Tensor:
        return module["a"](one.phi[:, :1]).sum() + module["b"](one.phi[:, 1:]).sum()

    for reduction, expected in (("sum", (2.5, 3.0)), ("mean", (1.25, 1.5))):
        per_image_clipped_backward(module, batch, loss, 2.5, reduction)
        grads = (float(module["a"].weight.grad), float(module["b"].weight.grad))
        assert grads == pytest.approx(expected, rel=1e-5)


def test_clip_setting_is_checked() -> None:
    with pytest.raises(CocoTasksError, match="training.clip"):
        TrainConfig(clip="global")
    model, training = preset("ranker")
    ranker = GGNNEstimator(model=model, training=replace(training, clip="per-image"))
    with pytest.raises(CocoTasksError, match="the ranker's steps are pairs"):
        ranker._check_data(hand_split([[(1, 1.0)]], phi=[0.0]))


def test_one_image_per_step_is_the_same_under_both_clips(world: Path) -> None:
    train = load_split(world / "annotations", "train", features=world / "features.h5")
    one = TrainConfig(epochs=1, learning_rates=(0.05,), images_per_step=1)
    step = GGNNEstimator(training=one, seed=4).fit(train)
    exact = GGNNEstimator(training=replace(one, clip="per-image"), seed=4).fit(train)
    assert step.history_ == exact.history_
    many = GGNNEstimator(training=replace(one, images_per_step=8, clip="per-image", clip_norm=0.5), seed=4).fit(train)
    assert np.isfinite(many.history_[0][0])
    assert many.history_ != GGNNEstimator(training=replace(one, images_per_step=8, clip_norm=0.5), seed=4).fit(
        train).history_
