"""Feature backbones built from core's weights registry (:mod:`cocotasks.weights`), loaded offline."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torchvision.models import get_model_builder

from cocotasks.io.file_hash import file_sha256
from cocotasks.weights import DEFAULT_WEIGHTS, RANDOM_WEIGHTS, architecture_of, require_weights_file, weights_named


@dataclass
class Backbone:
    """A feature extractor ``(n, 3, S, S) -> (n, dim)`` with the preprocessing of its weights."""

    name: str
    module: nn.Module
    weights: str
    weights_sha256: str
    dim: int
    mean: tuple[float, ...]
    std: tuple[float, ...]


def load_backbone(weights: str = DEFAULT_WEIGHTS, pretrained: bool = True) -> Backbone:
    """The backbone of torchvision weights ``weights`` without its classifier; the file must be on disk.

    ``pretrained=False`` gives the same architecture with a random initialisation (seeded), for tests
    and pipeline checks.
    """
    named = weights_named(weights)
    architecture = architecture_of(named)
    build = get_model_builder(architecture.name)
    transform = named.transforms()
    if pretrained:
        path = require_weights_file(named)
        module = build(weights=named)
        tag, sha = str(named), file_sha256(path)
    else:
        with torch.random.fork_rng():
            torch.manual_seed(0)
            module = build(weights=None)
        tag, sha = RANDOM_WEIGHTS, "random-init-seed-0"
    setattr(module, architecture.classifier, nn.Identity())
    return Backbone(architecture.name, module, tag, sha, architecture.feature_dim,
                    tuple(transform.mean), tuple(transform.std))


def freeze_batchnorm(module: nn.Module) -> None:
    """Keep BatchNorm running statistics fixed (eval mode); its affine weights still train, as the authors'."""
    for layer in module.modules():
        if isinstance(layer, nn.modules.batchnorm._BatchNorm):
            layer.eval()
