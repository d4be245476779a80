"""The context network a model config names: the paper's GGNN or the scene transformer."""

from __future__ import annotations

from torch import nn

from cocotasks.model.ggnn import GGNN, GGNNConfig
from cocotasks.model.scene_transformer import SceneTransformer


def network(config: GGNNConfig, n_outputs: int, feature_dim: int | None) -> nn.Module:
    """``SceneTransformer`` for ``context = "transformer"``, else ``GGNN``."""
    cls = SceneTransformer if config.context == "transformer" else GGNN
    return cls(config, n_outputs, feature_dim)
