"""Dropout with a cheap mask: eight mask bytes per 64-bit random draw instead of one draw per element.

For a rate that is a multiple of 1/256 (the paper's 0.25 is 64/256) the mask has the distribution of
``nn.Dropout``'s; on a CPU it is several times faster, which matters for the 2048-d auxiliary input.
Other rates, and other devices, draw one uniform number per element.
"""

from __future__ import annotations

import math

import torch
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

    def mask(self, shape: tuple[int, ...], like: torch.Tensor) -> torch.Tensor | None:
        """A multiplier of ``shape`` (0 or 1/(1−p), the dtype and device of ``like``); None when off."""
        if not self.training or self.p == 0.0:
            return None
        if self.threshold is None or like.device.type != "cpu":
            keep = torch.rand(shape, device=like.device) >= self.p
            return keep.to(like.dtype).mul_(1.0 / (1.0 - self.p))
        n = math.prod(shape)
        words = torch.randint(-(2**63), 2**63 - 1, ((n + 7) // 8,), dtype=torch.int64)
        levels = words.view(torch.uint8)[:n].view(shape).to(like.dtype)
        # byte >= threshold as 0 / 1 in float arithmetic: torch's uint8 comparison is not vectorised
        return levels.sub_(self.threshold - 1).clamp_(0.0, 1.0).mul_(1.0 / (1.0 - self.p))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        mask = self.mask(tuple(x.shape), x)
        return x if mask is None else x * mask

    def extra_repr(self) -> str:
        return f"p={self.p}"
