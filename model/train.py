"""The one training loop (GGNN, ablations and baselines alike): losses, optimiser, epochs.

A step sees whole images (``images_per_step`` of them, or 1 for the authors' scheme). Each image's
loss is its per-task mean over its objects, summed over the tasks whose list holds the image; a
step adds (``reduction = "sum"``, SGD with one image per step, accumulated) or averages the images.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from typing import ClassVar

import torch
import torch.nn.functional as F
from torch import nn
from tqdm import tqdm

from cocotasks.io.errors import CocoTasksError
from cocotasks.model.clipping import per_image_clipped_backward
from cocotasks.model.data import Batch
from cocotasks.model.ranker_pairs import pairwise_loss
from cocotasks.model.run_section import RunSection

OPTIMIZERS = ("sgd", "adam")
REDUCTIONS = ("sum", "mean")
CLIPS = ("step", "per-image")


@dataclass(frozen=True)
class TrainConfig(RunSection):
    """Optimisation settings; defaults are the paper's (SGD, 1e-2/1e-3/1e-4, clip 15, ≤64 objects).

    ``clip_norm`` = 0 turns clipping off, as ``max_objects_per_image = 0`` turns off the cap. ``clip``
    says what is clipped: ``"step"`` (default) the norm of the step's gradient, at ``clip_norm`` × the
    images of the step when their losses are summed (``clip_norm`` when averaged) — this bounds
    their mean gradient norm at ``clip_norm``, not each image's; ``"per-image"`` each image's gradient
    at ``clip_norm`` before they are added, exactly the authors' clip (slower, see
    :mod:`cocotasks.model.clipping`). With ``images_per_step = 1`` the two are the same: the authors'
    scheme. ``pairs_per_step``: the ranker's minibatch of pairs (see :mod:`cocotasks.model.ranker_pairs`).
    """

    SECTION: ClassVar[str] = "training"

    epochs: int = 3
    learning_rates: tuple[float, ...] = (1e-2, 1e-3, 1e-4)
    optimizer: str = "sgd"
    momentum: float = 0.0
    clip_norm: float = 15.0
    clip: str = "step"
    images_per_step: int = 32
    reduction: str = "sum"
    max_objects_per_image: int = 64
    main_weight: float = 10.0
    aux_weight: float = 1.0
    pairs_per_step: int = 32

    def __post_init__(self) -> None:
        object.__setattr__(self, "learning_rates", tuple(float(x) for x in self.learning_rates))
        if len(self.learning_rates) != self.epochs:
            raise CocoTasksError(f"training.learning_rates: give one rate per epoch ({self.epochs}), "
                                 f"got {len(self.learning_rates)}")
        if self.optimizer not in OPTIMIZERS:
            raise CocoTasksError(f"training.optimizer: expected one of {OPTIMIZERS}, got {self.optimizer!r}")
        if self.reduction not in REDUCTIONS:
            raise CocoTasksError(f"training.reduction: expected one of {REDUCTIONS}, got {self.reduction!r}")
        if self.clip not in CLIPS:
            raise CocoTasksError(f"training.clip: expected one of {CLIPS}, got {self.clip!r}")
        if self.images_per_step < 1 or self.epochs < 1 or self.pairs_per_step < 1:
            raise CocoTasksError("training: epochs, images_per_step and pairs_per_step must be at least 1")

    def stretched(self, epochs: int) -> TrainConfig:
        """The same schedule over ``epochs`` epochs: the first rate is held longer (or cut short)."""
        if epochs < 1:
            raise CocoTasksError(f"training.epochs: must be at least 1, got {epochs}")
        rates = self.learning_rates
        tail = rates[1:][-(epochs - 1):] if epochs > 1 else ()
        return replace(self, epochs=epochs, learning_rates=(rates[0],) * (epochs - len(tail)) + tail)


def _per_image_weights(batch: Batch) -> torch.Tensor:
    """``member / objects-in-image``: each image's objects share a weight of 1 per task."""
    counts = torch.bincount(batch.segments, minlength=batch.n_images).to(batch.labels.dtype)
    return batch.member.to(batch.labels.dtype) / counts[batch.segments].unsqueeze(1)


def bce_loss(logits: torch.Tensor, batch: Batch, reduction: str) -> torch.Tensor:
    """Masked binary cross entropy: per image the mean over objects, summed over its tasks."""
    losses = F.binary_cross_entropy_with_logits(logits, batch.labels, reduction="none")
    total = (losses * _per_image_weights(batch)).sum()
    return total if reduction == "sum" else total / batch.n_images


def step_loss(outputs: tuple[torch.Tensor, torch.Tensor | None], batch: Batch, loss: str,
              config: TrainConfig) -> torch.Tensor:
    """Loss of one step: main head, plus the auxiliary head weighted ``main:aux``."""
    main, aux = outputs
    fn = bce_loss if loss == "bce" else pairwise_loss
    value = fn(main, batch, config.reduction)
    if aux is None:
        return value
    aux_value = fn(aux, batch, config.reduction)
    return (config.main_weight * value + config.aux_weight * aux_value) / (config.main_weight + config.aux_weight)


def clip_threshold(config: TrainConfig, n_images: int) -> float:
    """Bound on the norm of a step's gradient (``clip = "step"``): n × ``clip_norm`` for the sum of n
    images' losses, ``clip_norm`` for their mean; one image (or ``"per-image"``) gets ``clip_norm``."""
    return config.clip_norm * (n_images if config.reduction == "sum" else 1)


def make_optimizer(module: nn.Module, config: TrainConfig) -> torch.optim.Optimizer:
    """SGD or Adam over the trainable parameters, at the first epoch's learning rate."""
    params = [p for p in module.parameters() if p.requires_grad]
    if config.optimizer == "adam":
        return torch.optim.Adam(params, lr=config.learning_rates[0])
    return torch.optim.SGD(params, lr=config.learning_rates[0], momentum=config.momentum)


def train_epoch(module: nn.Module, optimizer: torch.optim.Optimizer, batches: Iterable[Batch],
                forward: Callable[[nn.Module, Batch], tuple[torch.Tensor, torch.Tensor | None]],
                loss: str, config: TrainConfig, epoch: int, device: str, total: int | None = None,
                progress: bool = False, desc: str = "train") -> float:
    """One pass over ``batches`` at the epoch's learning rate; returns the mean loss per image."""
    for group in optimizer.param_groups:
        group["lr"] = config.learning_rates[epoch]
    module.train()
    summed, images = 0.0, 0
    for batch in tqdm(batches, total=total, desc=f"{desc} epoch {epoch + 1}", disable=not progress,
                      leave=False, unit="step"):
        batch = batch.to(device)
        optimizer.zero_grad(set_to_none=True)
        if config.clip == "per-image" and config.clip_norm > 0 and batch.n_images > 1:
            value = per_image_clipped_backward(
                module, batch, lambda one: step_loss(forward(module, one), one, loss, config),
                config.clip_norm, config.reduction)
        else:
            value = step_loss(forward(module, batch), batch, loss, config)
            value.backward()
            if config.clip_norm > 0:
                nn.utils.clip_grad_norm_(module.parameters(), clip_threshold(config, batch.n_images))
        optimizer.step()
        summed += float(value.detach()) * (1 if config.reduction == "sum" else batch.n_images)
        images += batch.n_images
    return summed / max(images, 1)
