"""The GGNN model: crop features, batched training, inference and checkpoints (paper §4).

The contract shared with the baselines (import these, do not copy them)::

    from cocotasks.model.data import load_split, SplitData       # one split as per-object arrays
    from cocotasks.model.estimator import GGNNEstimator          # fit(train) -> self, predict_proba
    from cocotasks.model.presets import PRESETS, TABLE_ROWS, preset   # every Table 2/3 row
    from cocotasks.model.predictions import write_predictions    # task_{t}_{split}.json results

    train = load_split("world/annotations", "train", features="world/features.h5")
    test = load_split("world/annotations", "test", features="world/features.h5",
                      detections="world/detections_test.json")        # or without: gt boxes
    model_cfg, train_cfg = preset("proposed-fusion")
    est = GGNNEstimator(model=model_cfg, training=train_cfg, seed=0).fit(train)
    write_predictions(test, est.predict_proba(test), "out/predictions", "test")

Modules: ``data`` (SplitData, batches with segment ids), ``feature_cache`` (HDF5 feature file),
``crops`` (square 1.2× crops), ``backbones`` (torchvision weights, offline), ``features``
(extraction), ``ggnn`` (GGNNConfig + network), ``train`` (TrainConfig, losses, the loop),
``estimator``, ``presets``, ``predictions``, ``checkpoints``, ``run_config`` (the TOML run file),
``finetune`` (end to end), ``context`` (the scene-context analysis of §5), and the ``features`` /
``train`` / ``predict`` / ``context`` commands in ``*_cli`` modules.

Node states for analyses: ``GGNNEstimator.node_states(data, task=None) -> (h0, hT)``, two
``(n_objects, hidden)`` arrays (``GGNN.node_states`` on one batch); ``scene_context(estimator, data)``
gives the §5 table. Both are exported here (loaded on first use, so importing a command stays light).

Training settings: the paper's three epochs suit COCO-Tasks (30k images, ~940 steps of 32 images
per epoch). On a small set such as the demo world (~1.1k training images) three batched epochs
are only ~100 steps: use ``images_per_step = 1`` (the authors' scheme) or more epochs.
"""

from __future__ import annotations

import importlib

_EXPORTS = {"GGNN": "ggnn", "GGNNConfig": "ggnn", "GGNNEstimator": "estimator", "scene_context": "context"}
__all__ = list(_EXPORTS)


def __getattr__(name: str) -> object:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
