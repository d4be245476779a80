"""Backbones named by their torchvision weights, loaded offline from torch's hub cache."""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import nn
from torchvision import models

from cocotasks.errors import CocoTasksError

# name -> (constructor, weights enum member, feature dimension)
BACKBONES = {
    "resnet101": (models.resnet101, models.ResNet101_Weights.IMAGENET1K_V1, 2048),
    "mobilenet_v2": (models.mobilenet_v2, models.MobileNet_V2_Weights.IMAGENET1K_V1, 1280),
}
RANDOM_WEIGHTS = "none"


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


def weights_file(name: str) -> Path:
    """Where torchvision looks for the weights file of backbone ``name``."""
    weights = BACKBONES[name][1]
    return Path(torch.hub.get_dir()) / "checkpoints" / Path(weights.url).name


@functools.cache
def _sha256(path: Path, mtime: float) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _strip_classifier(name: str, module: nn.Module) -> nn.Module:
    if name == "resnet101":
        module.fc = nn.Identity()
    else:
        module.classifier = nn.Identity()
    return module


def load_backbone(name: str, pretrained: bool = True) -> Backbone:
    """Build backbone ``name`` without its classifier; ImageNet weights must already be on disk.

    ``pretrained=False`` gives a random initialisation (seeded), for tests and pipeline checks.
    """
    if name not in BACKBONES:
        raise CocoTasksError(f"unknown backbone {name!r}; known: {', '.join(BACKBONES)}")
    constructor, weights, dim = BACKBONES[name]
    transform = weights.transforms()
    if pretrained:
        path = weights_file(name)
        if not path.is_file():
            raise CocoTasksError(f"weights file not found: place {path.name} in {path.parent} "
                                 "(`cocotasks setup-weights` does it for mobilenet_v2)")
        module = constructor(weights=weights)
        tag, sha = str(weights), _sha256(path, path.stat().st_mtime)
    else:
        with torch.random.fork_rng():
            torch.manual_seed(0)
            module = constructor(weights=None)
        tag, sha = RANDOM_WEIGHTS, "random-init-seed-0"
    return Backbone(name, _strip_classifier(name, module), tag, sha, dim,
                    tuple(transform.mean), tuple(transform.std))


def freeze_batchnorm(module: nn.Module) -> None:
    """Keep BatchNorm running statistics fixed (eval mode); its affine weights still train, as the authors'."""
    for layer in module.modules():
        if isinstance(layer, nn.modules.batchnorm._BatchNorm):
            layer.eval()
