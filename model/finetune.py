"""End-to-end fine-tuning: crops go through the backbone inside the training step.

BatchNorm running statistics stay frozen (eval mode), as the authors'; BatchNorm affine weights train.

For GPU users (``cocotasks train --finetune``); the same loop and losses as on cached features.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch
from torch import nn
from torch.utils.data import DataLoader, Dataset

from cocotasks.io.errors import CocoTasksError
from cocotasks.model.backbones import freeze_batchnorm, load_backbone
from cocotasks.model.crops import crop_objects, normalise, read_rgb
from cocotasks.model.data import Batch, make_batch
from cocotasks.model.ggnn import GGNN, GGNNConfig
from cocotasks.model.ranker_pairs import PairMinibatches, Pairs, make_pair_batch
from cocotasks.model.run_section import RunSection
from cocotasks.split import SplitData
from cocotasks.weights import DEFAULT_WEIGHTS, weights_named


@dataclass(frozen=True)
class FinetuneConfig(RunSection):
    """Backbone trained with the GGNN: its torchvision weights, ImageNet start (or random), crop size, workers."""

    SECTION: ClassVar[str] = "finetune"

    weights: str = DEFAULT_WEIGHTS
    pretrained: bool = True
    crop_size: int = 224
    workers: int = 2

    def __post_init__(self) -> None:
        try:
            weights_named(self.weights)
        except CocoTasksError as exc:
            raise CocoTasksError(f"finetune.weights: {exc}") from None


class EndToEnd(nn.Module):
    """Backbone + GGNN; the backbone's BatchNorm layers stay in eval mode while training."""

    def __init__(self, finetune: FinetuneConfig, model: GGNNConfig, n_outputs: int) -> None:
        super().__init__()
        if model.visual_input != "phi":
            raise CocoTasksError("fine-tuning trains the backbone: it needs model.visual_input = 'phi'")
        backbone = load_backbone(finetune.weights, finetune.pretrained)
        self.backbone = backbone.module
        self.mean, self.std = backbone.mean, backbone.std
        self.ggnn = GGNN(model, n_outputs, backbone.dim)
        freeze_batchnorm(self.backbone)

    def train(self, mode: bool = True) -> EndToEnd:
        super().train(mode)
        freeze_batchnorm(self.backbone)
        return self


def forward_crops(module: EndToEnd, batch: Batch) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Backbone features of the batch's crops, then the GGNN."""
    phi = module.backbone(normalise(batch.crops, module.mean, module.std))
    return module.ggnn(phi, batch.classes, batch.scores, batch.segments, batch.n_images)


class CropBatches(Dataset):
    """Item k: batch k of whole images (fixed order and subsampling seed), with its crops."""

    def __init__(self, data: SplitData, order: np.ndarray, images_per_batch: int, crop_size: int,
                 max_objects_per_image: int | None, seed: int) -> None:
        self.data, self.order, self.step = data, order, images_per_batch
        self.crop_size, self.cap, self.seed = crop_size, max_objects_per_image, seed

    def __len__(self) -> int:
        return -(-len(self.order) // self.step)

    def __getitem__(self, k: int) -> Batch:
        images = self.order[k * self.step:(k + 1) * self.step]
        batch = make_batch(self.data, images, self.cap, np.random.default_rng((self.seed, k)))
        return add_crops(self.data, batch, images, self.crop_size)


class CropPairBatches(Dataset):
    """Item k: the ranker's minibatch k of pairs (:class:`PairMinibatches`), with the crops of its images."""

    def __init__(self, data: SplitData, pairs: Pairs, pairs_per_step: int, crop_size: int, seed: int) -> None:
        self.data, self.crop_size = data, crop_size
        self.minibatches = PairMinibatches(pairs, pairs_per_step, seed)

    def __len__(self) -> int:
        return len(self.minibatches)

    def __getitem__(self, k: int) -> Batch:
        batch = make_pair_batch(self.data, self.minibatches[k])
        return add_crops(self.data, batch, batch.images, self.crop_size)


def add_crops(data: SplitData, batch: Batch, images: np.ndarray, crop_size: int) -> Batch:
    """Read the batch's images (in batch order) and attach the crops of its objects."""
    rows, segments = batch.rows.numpy(), batch.segments.numpy()
    crops = []
    for s, index in enumerate(images):
        path = data.image_paths[index]
        picture = read_rgb(str(path))
        if picture is None:
            raise CocoTasksError(f"{path}: cannot decode the image")
        crops.append(crop_objects(picture, data.boxes_xywh[rows[segments == s]], crop_size))
    batch.crops = torch.cat(crops)
    return batch


def _as_is(batch: Batch) -> Batch:
    return batch


def iter_crop_batches(data: SplitData, finetune: FinetuneConfig, images_per_batch: int, shuffle: bool,
                      seed: int, max_objects_per_image: int | None) -> Iterator[Batch]:
    """Batches like :func:`~cocotasks.model.data.iter_batches`, with crops read in loader workers."""
    order = np.random.default_rng(seed).permutation(data.n_images) if shuffle else np.arange(data.n_images)
    dataset = CropBatches(data, order, images_per_batch, finetune.crop_size, max_objects_per_image, seed)
    return iter(DataLoader(dataset, batch_size=None, collate_fn=_as_is, num_workers=finetune.workers))


def iter_crop_pair_batches(data: SplitData, pairs: Pairs, finetune: FinetuneConfig, pairs_per_step: int,
                           seed: int) -> Iterator[Batch]:
    """The ranker's pair minibatches (see :mod:`~cocotasks.model.ranker_pairs`) with crops, read in workers."""
    dataset = CropPairBatches(data, pairs, pairs_per_step, finetune.crop_size, seed)
    return iter(DataLoader(dataset, batch_size=None, collate_fn=_as_is, num_workers=finetune.workers))
