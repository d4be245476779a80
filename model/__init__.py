"""The GGNN model: crop features, batched training, inference and checkpoints (paper §4).

The face this package shows the baselines (import these names from ``cocotasks.model``, nothing
deeper); the split they work on is core's :mod:`cocotasks.split`::

    from cocotasks.model import GGNNEstimator, preset             # every Table 2/3 learned row
    from cocotasks.split import load_split                        # one split as per-object arrays
    from cocotasks.task_results import write_results              # task_{t}_{split}.json files

    train = load_split("world/annotations", "train", features="world/features.h5")
    test = load_split("world/annotations", "test", features="world/features.h5",
                      detections="world/detections_test.json")        # or without: gt boxes
    model_cfg, train_cfg = preset("proposed-fusion")
    est = GGNNEstimator(model=model_cfg, training=train_cfg, seed=0).fit(train)
    write_results(est.predict_results(test), "out/predictions", "test")

Modules: ``data`` (batches with segment ids), ``crops`` (square 1.2× crops), ``backbones``
(torchvision weights, offline), ``features`` (extraction into core's feature file), ``ggnn``
(GGNNConfig + network), ``train`` (TrainConfig, losses, the loop), ``ggnn_estimator``, ``presets``,
``checkpoints``, ``run_config`` (the TOML run file), ``finetune`` (end to end), ``context_analysis`` (the
scene-context analysis of §5), and the ``features`` / ``train`` / ``predict`` / ``context`` commands
in ``*_cli`` modules.

Node states for analyses: ``GGNNEstimator.node_states(split, task=None) -> (h0, hT)``, two
``(n_objects, hidden)`` arrays (``GGNN.node_states`` on one batch); ``scene_context(estimator, split)``
gives the §5 table.

Training settings: ``preset(name, protocol)`` gives a row as the paper's text (``"paper"``, the
default) or the authors' released code (``"authors"``) describes it (docs/protocols.md); both train on
one image per step, as the paper (3 epochs over 30k images are ~90,000 steps). ``TrainConfig()`` alone
batches 32 images per step; on a small set such as the demo world use more epochs.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from cocotasks.model.checkpoints import load_checkpoint, save_checkpoint
    from cocotasks.model.context_analysis import scene_context
    from cocotasks.model.finetune import FinetuneConfig
    from cocotasks.model.ggnn import GGNN, GGNNConfig
    from cocotasks.model.ggnn_estimator import GGNNEstimator
    from cocotasks.model.presets import DEFAULT_PROTOCOL, PRESETS, PROTOCOLS, TABLE_ROWS, check_protocol, preset
    from cocotasks.model.train import TrainConfig

# exported name -> module; imported on first use, so that `cocotasks CMD --help` does not load torch
_EXPORTS = {"GGNNEstimator": "ggnn_estimator", "GGNNConfig": "ggnn", "TrainConfig": "train", "PRESETS": "presets",
            "TABLE_ROWS": "presets", "preset": "presets", "PROTOCOLS": "presets", "DEFAULT_PROTOCOL": "presets",
            "check_protocol": "presets", "FinetuneConfig": "finetune", "GGNN": "ggnn",
            "scene_context": "context_analysis", "save_checkpoint": "checkpoints", "load_checkpoint": "checkpoints"}
__all__ = ["DEFAULT_PROTOCOL", "FinetuneConfig", "GGNN", "GGNNConfig", "GGNNEstimator", "PRESETS", "PROTOCOLS",
           "TABLE_ROWS", "TrainConfig", "check_protocol", "preset", "scene_context", "save_checkpoint",
           "load_checkpoint"]


def __getattr__(name: str) -> object:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
