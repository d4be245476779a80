"""The rows of the paper's Tables 2 and 3 as model and training settings (names as in the paper)."""

from __future__ import annotations

from dataclasses import replace

from cocotasks.io.errors import CocoTasksError
from cocotasks.model.ggnn import GGNNConfig
from cocotasks.model.train import TrainConfig

_CLASSIFIER = GGNNConfig(joint=False, class_input=False, steps=0, weighted_aggregation=False, aux_loss=False)
_PROPOSED = GGNNConfig()
_SCENE_TRANSFORMER = replace(_PROPOSED, context="transformer", box_input=True, image_token=True)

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
    "scene-transformer": _SCENE_TRANSFORMER,
    "scene-transformer-fusion": replace(_SCENE_TRANSFORMER, fusion=True),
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
    "scene-transformer": "scene transformer (ours, +aux)",
    "scene-transformer-fusion": "scene transformer + fusion (ours)",
}

PROTOCOLS = ("paper", "authors")
# The paper's text is the method the toolkit rebuilds; where the released code differs, the
# differences are accidents of that code (see docs/protocols.md), kept under "authors" to reproduce
# its figures.
DEFAULT_PROTOCOL = "paper"

# Both protocols train on one image per step (the text: "each minibatch from objects inside a single
# image"; the code does the same). "authors" clips each image's gradient when steps are batched, as its
# clip is per image, and its 64-object cap draws with replacement.
_TRAINING = {"paper": TrainConfig(images_per_step=1),
             "authors": TrainConfig(images_per_step=1, clip="per-image", cap_replacement=True)}

# The ranker follows Deep Relative Attributes: one network per task, Adam at 1e-4 for three epochs
# over the task's pairs (the text), which the authors' code steps down tenfold each epoch; the mean
# loss of 32 pairs a step; no clipping (the authors' clip call comes before the backward pass, so it
# never touches a gradient).
_RANKER_RATES = {"paper": (1e-4, 1e-4, 1e-4), "authors": (1e-4, 1e-5, 1e-6)}

# What the authors' code changes in the rows' models: every ranked candidate, by the test set's n; the
# classifier's two-logit softmax head; the box input's swapped normalisation.
_AUTHORS_MODEL = {"ranker": {"rank_n": "global"}, "classifier": {"two_logit": True},
                  "no-visual-box": {"box_normalisation": "swapped"}}


def check_protocol(protocol: str) -> str:
    """``protocol`` when it is one of :data:`PROTOCOLS`; else a one-line error."""
    if protocol not in PROTOCOLS:
        raise CocoTasksError(f"protocol: expected one of {', '.join(PROTOCOLS)}, got {protocol!r}")
    return protocol


def preset(name: str, protocol: str = DEFAULT_PROTOCOL) -> tuple[GGNNConfig, TrainConfig]:
    """Model and training settings of a named row (``PRESETS`` keys) under ``protocol``: ``"paper"``
    follows the paper's text where it is explicit, ``"authors"`` the released code where it differs."""
    if name not in PRESETS:
        raise CocoTasksError(f"unknown preset {name!r}; known: {', '.join(PRESETS)}")
    check_protocol(protocol)
    model = PRESETS[name]
    if protocol == "authors":
        model = replace(model, **_AUTHORS_MODEL.get(name, {}))
    if name == "ranker":
        return model, TrainConfig(optimizer="adam", learning_rates=_RANKER_RATES[protocol], reduction="mean",
                                  clip_norm=0.0, pairs_per_step=32)
    return model, _TRAINING[protocol]
