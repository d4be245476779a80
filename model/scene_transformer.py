"""The scene transformer: self-attention over an image's objects in place of the GGNN's summed messages.

Same inputs and heads as the proposed model (row (e)): a token per candidate object starts as the GGNN's
h⁰ = ReLU(W_φ φ) ⊙ ReLU(W_c ĉ) (plus a learned code of the normalised box with ``box_input``); ``layers``
pre-norm encoder layers of ``heads``-head self-attention and a feed-forward block follow, attention
confined to the tokens of one image by a padding mask; with ``weighted_aggregation`` a detection's
score d_j enters as an additive ``log d_j`` bias on the logits of it as a key, so a doubtful detection
is listened to less (the GGNN weights its messages by d_j). With ``image_token`` each image gets one more
token, ReLU(W_I φ_image) from the backbone feature of the whole image, which every object attends to (its
own output is not scored). The head reads [h⁰; hᴸ] and the auxiliary head φ alone, exactly as the GGNN's,
so losses, fusion, training and the estimator are shared.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from cocotasks.io.errors import CocoTasksError
from cocotasks.model.dropout import BitDropout
from cocotasks.model.ggnn import GGNNConfig, class_encoder, initial_states, visual_encoder, visual_input_dim

MIN_SCORE = 1e-6  # log d_j stays finite for a score of 0


def padded(values: torch.Tensor, segments: torch.Tensor, n_images: int, lead: int = 0,
           ) -> tuple[torch.Tensor, torch.Tensor]:
    """Rows grouped by image (``segments`` non-decreasing) as ``(n_images, lead + longest, dim)`` after ``lead``
    empty slots, and each row's slot."""
    counts = torch.bincount(segments, minlength=n_images)
    first = torch.cumsum(counts, 0) - counts
    slot = torch.arange(len(segments), device=segments.device) - first[segments] + lead
    out = values.new_zeros((n_images, lead + (int(counts.max()) if len(counts) else 0), values.shape[1]))
    out[segments, slot] = values
    return out, slot


class EncoderLayer(nn.Module):
    """Pre-norm multi-head self-attention and feed-forward, with an additive attention bias."""

    def __init__(self, hidden: int, heads: int, dropout: float) -> None:
        super().__init__()
        self.heads = heads
        self.norm1, self.norm2 = nn.LayerNorm(hidden), nn.LayerNorm(hidden)
        self.qkv = nn.Linear(hidden, 3 * hidden)
        self.out = nn.Linear(hidden, hidden)
        self.ff = nn.Sequential(nn.Linear(hidden, 2 * hidden), nn.ReLU(), nn.Linear(2 * hidden, hidden))
        self.drop = BitDropout(dropout)

    def forward(self, x: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
        """``x`` ``(images, tokens, hidden)``; ``bias`` ``(images, 1, 1, tokens)`` added to every query's logits."""
        n, length, hidden = x.shape
        q, k, v = self.qkv(self.norm1(x)).view(n, length, 3, self.heads, hidden // self.heads).permute(2, 0, 3, 1, 4)
        attended = F.scaled_dot_product_attention(q, k, v, attn_mask=bias)
        x = x + self.drop(self.out(attended.transpose(1, 2).reshape(n, length, hidden)))
        return x + self.drop(self.ff(self.norm2(x)))


class SceneTransformer(nn.Module):
    """Token per object, self-attention within each image; ``forward``/``node_states`` as :class:`GGNN`'s."""

    def __init__(self, config: GGNNConfig, n_outputs: int, feature_dim: int | None) -> None:
        super().__init__()
        self.config = config
        hidden = config.hidden
        input_dim = visual_input_dim(config, feature_dim)
        self.visual = visual_encoder(config.visual_input, input_dim, hidden) if input_dim else None
        self.classes = class_encoder(hidden) if config.class_input else None
        self.box = nn.Linear(4, hidden) if config.box_input else None
        self.image = nn.Linear(input_dim, hidden) if config.image_token else None
        self.layers = nn.ModuleList(EncoderLayer(hidden, config.heads, config.dropout) for _ in range(config.layers))
        self.norm = nn.LayerNorm(hidden)
        self.head = nn.Sequential(nn.Linear(2 * hidden, hidden), nn.ReLU(), BitDropout(config.dropout),
                                  nn.Linear(hidden, n_outputs))
        self.aux = nn.Sequential(BitDropout(config.dropout), nn.Linear(input_dim, n_outputs)) \
            if config.aux_loss else None

    def forward(self, visual: torch.Tensor | None, classes: torch.Tensor, scores: torch.Tensor, segments: torch.Tensor,
                n_images: int, boxes: torch.Tensor | None = None, images: torch.Tensor | None = None,
                ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Logits of the main and the auxiliary head (arguments as :meth:`GGNN.forward`; ``images`` the
        whole-image features ``(n_images, D)``, read with ``image_token``)."""
        h0, h = self.node_states(visual, classes, scores, segments, n_images, boxes, images)
        aux = self.aux(visual) if self.aux is not None else None
        return self.head(torch.cat([h0, h], dim=1)), aux

    def node_states(self, visual: torch.Tensor | None, classes: torch.Tensor, scores: torch.Tensor,
                    segments: torch.Tensor, n_images: int, boxes: torch.Tensor | None = None,
                    images: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """The object tokens' states before the first layer (h⁰, as the GGNN's) and after the last:
        ``(n_objects, hidden)``."""
        h0 = initial_states(self, visual, classes, boxes)
        x, slot = padded(h0, segments, n_images, lead=0 if self.image is None else 1)
        key_bias = torch.full(x.shape[:2], float("-inf"), dtype=x.dtype, device=x.device)
        key_bias[segments, slot] = torch.log(scores.clamp_min(MIN_SCORE)) if self.config.weighted_aggregation \
            else torch.zeros_like(scores)
        if self.image is not None:
            if images is None:
                raise CocoTasksError("model.image_token needs whole-image features (a feature file made by "
                                     "`cocotasks features` of this version)")
            x[:, 0], key_bias[:, 0] = torch.relu(self.image(images)), 0.0
        bias = key_bias[:, None, None, :]
        for layer in self.layers:
            x = layer(x, bias)
        return h0, self.norm(x)[segments, slot]
