"""The GGNN of SPEC §6 with one switch per ablation, over pad-free batches of many images.

Every row of the paper's Tables 2 and 3 is a :class:`GGNNConfig` (see ``cocotasks.model.presets``):

* ``joint`` — one network with an output per task (False: one network per task, one output).
* ``visual_input`` — ``"phi"`` backbone features, ``"box"`` the normalised box, ``"none"``.
* ``class_input`` — multiply by ReLU(W_c ĉ), ĉ the one-hot COCO class (90 slots).
* ``steps`` — GGNN propagation steps T; 0 gives a classifier, as the authors': without class input
  dropout on the visual input then one linear layer (classifier, joint classifier, ranker); with it
  dropout on h⁰ then one linear layer ((b) + class input).
* ``weighted_aggregation`` — messages weighted by detection scores d_j (1 on ground-truth boxes).
* ``aux_loss`` — auxiliary head on the visual input alone, loss (10·main + 1·aux) / 11.
* ``fusion`` — at test, average the main and auxiliary probabilities.
* ``loss`` — ``"bce"`` or ``"pairwise"`` (the ranker: σ(r_i − r_j) against 1 / 0.5 targets).
* ``two_logit`` — the classifier's head as the authors': ``Linear(d → 2)`` per output with softmax
  cross-entropy; the network returns z₁ − z₀, whose BCE and sigmoid are that loss and softmax's p.
* ``box_normalisation`` — ``"image"`` (x/W, y/H, w/W, h/H, the paper's text) or ``"swapped"`` (the
  authors' code: x and w by the height, y and h by the width).
* ``rank_n`` — the ranker's test score c = 1 − (r − 1)/n: ``"image"`` ranks the image's candidates
  scoring ≥ 0.1 with n of them (the paper's text); ``"global"`` ranks every candidate with n the largest
  per-image count of the task's test images (the authors' code).
* ``context`` — ``"ggnn"`` (the paper's propagation) or ``"transformer"`` (``layers`` of ``heads``-head
  self-attention within each image: :mod:`cocotasks.model.scene_transformer`).
* ``box_input`` — add a learned code of the normalised box to the node init h⁰ (ours, not the paper's).
* ``image_token`` — the transformer's extra token per image, from the backbone on the whole image (ours).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch
from torch import nn

from cocotasks.categories import NUM_CLASS_SLOTS
from cocotasks.io.errors import CocoTasksError
from cocotasks.model.dropout import BitDropout
from cocotasks.model.run_section import RunSection

VISUAL_INPUTS = ("phi", "box", "none")
BOX_CODE = 16  # the authors' box input: Linear(4 -> 16, with bias), then the bias-free W_φ (16 -> hidden)
LOSSES = ("bce", "pairwise")
BOX_NORMALISATIONS = ("image", "swapped")
RANK_NS = ("image", "global")
CONTEXTS = ("ggnn", "transformer")


@dataclass(frozen=True)
class GGNNConfig(RunSection):
    """Architecture switches (defaults: the proposed model, row (e))."""

    SECTION: ClassVar[str] = "model"

    joint: bool = True
    visual_input: str = "phi"
    class_input: bool = True
    steps: int = 3
    weighted_aggregation: bool = True
    aux_loss: bool = True
    fusion: bool = False
    loss: str = "bce"
    hidden: int = 128
    dropout: float = 0.25
    two_logit: bool = False
    box_normalisation: str = "image"
    rank_n: str = "image"
    context: str = "ggnn"
    layers: int = 2
    heads: int = 4
    box_input: bool = False
    image_token: bool = False

    @property
    def direct(self) -> bool:
        """No steps and no class input: dropout on the visual input, then one linear layer."""
        return self.steps == 0 and not self.class_input

    def __post_init__(self) -> None:
        if self.visual_input not in VISUAL_INPUTS:
            raise CocoTasksError(f"model.visual_input: expected one of {VISUAL_INPUTS}, got {self.visual_input!r}")
        if self.loss not in LOSSES:
            raise CocoTasksError(f"model.loss: expected one of {LOSSES}, got {self.loss!r}")
        if self.visual_input == "none" and not self.class_input:
            raise CocoTasksError("model: without visual input the class input is needed (class_input = true)")
        if self.aux_loss and self.visual_input == "none":
            raise CocoTasksError("model.aux_loss: the auxiliary head needs a visual input")
        if self.fusion and not self.aux_loss:
            raise CocoTasksError("model.fusion: fusion averages with the auxiliary head; set aux_loss = true")
        if self.box_normalisation not in BOX_NORMALISATIONS:
            raise CocoTasksError(f"model.box_normalisation: expected one of {BOX_NORMALISATIONS}, "
                                 f"got {self.box_normalisation!r}")
        if self.rank_n not in RANK_NS:
            raise CocoTasksError(f"model.rank_n: expected one of {RANK_NS}, got {self.rank_n!r}")
        if self.two_logit and not (self.direct and self.loss == "bce" and not self.aux_loss):
            raise CocoTasksError("model.two_logit: only the classifier's head (steps = 0, no class input, "
                                 "bce loss, no aux_loss) has two logits")
        if self.steps < 0 or self.hidden < 1 or not 0.0 <= self.dropout < 1.0:
            raise CocoTasksError("model: steps >= 0, hidden >= 1 and 0 <= dropout < 1 are required")
        if self.context not in CONTEXTS:
            raise CocoTasksError(f"model.context: expected one of {CONTEXTS}, got {self.context!r}")
        if self.context == "transformer" and (self.layers < 1 or self.heads < 1 or self.hidden % self.heads):
            raise CocoTasksError("model: the transformer needs layers >= 1 and heads >= 1 dividing hidden")
        if self.box_input and self.visual_input == "box":
            raise CocoTasksError("model.box_input: the box is the visual input already (visual_input = 'box')")
        if self.image_token and (self.context != "transformer" or self.visual_input != "phi"):
            raise CocoTasksError("model.image_token: a token of the transformer (context = 'transformer') from "
                                 "the whole image's backbone feature (visual_input = 'phi')")
        if self.box_input and self.steps == 0 and self.context == "ggnn":
            raise CocoTasksError("model.box_input: adds to the node init h0, which a model without steps lacks")

    @property
    def propagates(self) -> bool:
        """Whether the model mixes an image's objects (so that h⁰ and hᵀ differ)."""
        return self.context == "transformer" or self.steps > 0


def segment_sum(values: torch.Tensor, segments: torch.Tensor, n_segments: int) -> torch.Tensor:
    """Sum the rows of ``values`` per segment id: ``(n_segments, dim)``."""
    out = values.new_zeros((n_segments, values.shape[1]))
    return out.index_add_(0, segments, values)


def visual_encoder(visual_input: str, input_dim: int, hidden: int) -> nn.Module:
    """W_φ without bias; for the normalised box the authors' Linear(4 → 16, bias) comes first."""
    if visual_input == "box":
        return nn.Sequential(nn.Linear(input_dim, BOX_CODE), nn.Linear(BOX_CODE, hidden, bias=False))
    return nn.Linear(input_dim, hidden, bias=False)


def initial_states(net: nn.Module, visual: torch.Tensor | None, classes: torch.Tensor,
                   boxes: torch.Tensor | None) -> torch.Tensor:
    """h⁰ = ReLU(W_φ φ) ⊙ ReLU(W_c ĉ) (either factor alone when the other is off), plus the box code."""
    h0 = torch.relu(net.visual(visual)) if net.visual is not None else None
    if net.classes is not None:
        c = torch.relu(net.classes(classes))
        h0 = c if h0 is None else h0 * c
    return h0 if net.box is None else h0 + net.box(boxes)


def visual_input_dim(config: GGNNConfig, feature_dim: int | None) -> int | None:
    """Width of the visual input: φ's, the box's 4, or None without one."""
    if config.visual_input == "phi" and not feature_dim:
        raise CocoTasksError("model.visual_input = 'phi' needs features (a feature file)")
    return {"phi": feature_dim, "box": 4, "none": None}[config.visual_input]


def class_encoder(hidden: int) -> nn.Embedding:
    """W_c ĉ as a lookup, initialised like the authors' bias-free ``Linear(90, hidden)``: U(±1/√90)."""
    table = nn.Embedding(NUM_CLASS_SLOTS, hidden)
    bound = 1.0 / NUM_CLASS_SLOTS ** 0.5
    nn.init.uniform_(table.weight, -bound, bound)
    return table


class GGNN(nn.Module):
    """Nodes are the objects of an image, fully connected; batches hold many images (segment ids)."""

    def __init__(self, config: GGNNConfig, n_outputs: int, feature_dim: int | None) -> None:
        super().__init__()
        self.config = config
        hidden = config.hidden
        input_dim = visual_input_dim(config, feature_dim)
        # classifier, joint classifier and ranker: dropout on the visual input, then one linear layer
        self.direct = config.direct
        self.visual = None if self.direct or not input_dim else visual_encoder(config.visual_input, input_dim, hidden)
        self.classes = class_encoder(hidden) if config.class_input else None
        self.box = nn.Linear(4, hidden) if config.box_input else None
        if config.steps > 0:
            self.message = nn.Linear(hidden, hidden)
            self.gru = nn.GRUCell(hidden, hidden)
            self.head = nn.Sequential(nn.Linear(2 * hidden, hidden), nn.ReLU(), BitDropout(config.dropout),
                                      nn.Linear(hidden, n_outputs))
        else:
            self.head = nn.Linear(input_dim if self.direct else hidden, n_outputs * (2 if config.two_logit else 1))
        self.drop = BitDropout(config.dropout)
        self.aux = nn.Sequential(BitDropout(config.dropout), nn.Linear(input_dim, n_outputs)) \
            if config.aux_loss else None

    def forward(self, visual: torch.Tensor | None, classes: torch.Tensor, scores: torch.Tensor, segments: torch.Tensor,
                n_images: int, boxes: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Logits ``(n_objects, n_outputs)`` of the main head and of the auxiliary head (or None).

        ``visual`` is φ or the normalised boxes (None without visual input), ``classes`` the class
        slots (id − 1), ``scores`` the detection scores d, ``segments`` the image of each object
        (non-decreasing), ``boxes`` the normalised boxes (read with ``box_input``).
        """
        aux = self.aux(visual) if self.aux is not None else None
        if self.direct:
            logits = self.head(self.drop(visual))
            return (logits[:, 1::2] - logits[:, 0::2] if self.config.two_logit else logits), aux
        h0, h = self.node_states(visual, classes, scores, segments, n_images, boxes)
        logits = self.head(self.drop(h0)) if self.config.steps == 0 else self.head(torch.cat([h0, h], dim=1))
        return logits, aux

    def node_states(self, visual: torch.Tensor | None, classes: torch.Tensor, scores: torch.Tensor,
                    segments: torch.Tensor, n_images: int, boxes: torch.Tensor | None = None,
                    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The hidden node representations h⁰ (before propagation) and hᵀ (after T steps), ``(n_objects, hidden)``.

        Arguments as for :meth:`forward`; with ``steps = 0`` hᵀ is h⁰. The main head reads [h⁰; hᵀ];
        the scene-context analysis (``cocotasks context``) compares neighbours by each.
        """
        if self.direct:
            raise CocoTasksError("this model (no steps, no class input) has no hidden node states")
        h0 = initial_states(self, visual, classes, boxes)
        d = scores.unsqueeze(1) if self.config.weighted_aggregation else None
        h = h0
        for _ in range(self.config.steps):
            m = self.message(h)
            if d is not None:
                m = m * d
            x = segment_sum(m, segments, n_images)[segments] - m
            h = self.gru(self.drop(x), h)
        return h0, h
