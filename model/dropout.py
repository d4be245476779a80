"""Dropout with a cheap mask: eight mask bytes per 64-bit random draw instead of one draw per element.

For a rate that is a multiple of 1/256 (the paper's 0.25 is 64/256) the mask has the distribution of
``nn.Dropout``'s; on a CPU it is several times faster, which matters for the 2048-d auxiliary input.
Other rates, and other devices, fall back to ``torch.nn.functional.dropout``.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

BYTE_LEVELS = 256


class ByteDropout(nn.Module):
    """Zero each element with probability ``p`` in training, scale the rest by 1/(1−p)."""

    def __init__(self, p: float) -> None:
        super().__init__()
        if not 0.0 <= p < 1.0:
            raise ValueError(f"dropout rate must be in [0, 1), got {p}")
        self.p = p
        levels = p * BYTE_LEVELS
        self.threshold = round(levels) if abs(levels - round(levels)) < 1e-9 else None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or self.p == 0.0:
            return x
        if self.threshold is None or x.device.type != "cpu":
            return F.dropout(x, self.p, training=True)
        n = x.numel()
        words = torch.randint(-(2**63), 2**63 - 1, ((n + 7) // 8,), dtype=torch.int64)
        keep = words.view(torch.uint8)[:n].view(x.shape) >= self.threshold
        return x * keep * (1.0 / (1.0 - self.p))

    def extra_repr(self) -> str:
        return f"p={self.p}"
