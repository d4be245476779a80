"""The rows of the paper's Tables 2 and 3 as model and training settings (names as in the paper)."""

from __future__ import annotations

from dataclasses import replace

from cocotasks.io.errors import CocoTasksError
from cocotasks.model.ggnn import GGNNConfig
from cocotasks.model.train import TrainConfig

_CLASSIFIER = GGNNConfig(joint=False, class_input=False, steps=0, weighted_aggregation=False, aux_loss=False)
_PROPOSED = GGNNConfig()

PRESETS: dict[str, GGNNConfig] = {
    "ranker": replace(_CLASSIFIER, loss="pairwise"),
    "classifier": _CLASSIFIER,
    "joint-classifier": replace(_CLASSIFIER, joint=True),
    "joint-classifier-class": replace(_CLASSIFIER, joint=True, class_input=True),
    "joint-ggnn-class": replace(_PROPOSED, weighted_aggregation=False, aux_loss=False),
    "weighted-aggregation": replace(_PROPOSED, aux_loss=False),
    "proposed": _PROPOSED,
    "proposed-fusion": replace(_PROPOSED, fusion=True),
    "no-visual": replace(_PROPOSED, visual_input="none", aux_loss=False),
    "no-visual-box": replace(_PROPOSED, visual_input="box", aux_loss=False),
}

TABLE_ROWS: dict[str, str] = {
    "ranker": "ranker",
    "classifier": "classifier",
    "joint-classifier": "(a) joint classifier",
    "joint-classifier-class": "(b) + class input",
    "joint-ggnn-class": "(c) joint GGNN + class",
    "weighted-aggregation": "(d) + weighted aggregation",
    "proposed": "(e) proposed (+aux)",
    "proposed-fusion": "(f) proposed + fusion",
    "no-visual": "(g) no visual input",
    "no-visual-box": "(h) no visual input + box",
}

# The ranker follows Deep Relative Attributes as the authors train it: one network per task, Adam at 1e-4
# for three epochs over the task's pairs, the mean loss of 32 pairs a step; no clipping (the authors'
# clip call comes before the backward pass, so it never touches a gradient).
RANKER_TRAINING = TrainConfig(optimizer="adam", learning_rates=(1e-4, 1e-4, 1e-4), reduction="mean",
                              clip_norm=0.0, pairs_per_step=32)


def preset(name: str) -> tuple[GGNNConfig, TrainConfig]:
    """Model and training settings of a named row (``PRESETS`` keys)."""
    if name not in PRESETS:
        raise CocoTasksError(f"unknown preset {name!r}; known: {', '.join(PRESETS)}")
    return PRESETS[name], RANKER_TRAINING if name == "ranker" else TrainConfig()
