"""Dropout with a cheap mask: a few random bits per element instead of one random float.

A rate that is a multiple of 1/256 is k / 2^b in lowest terms (the paper's 0.25 is 1 / 2^2): an
element is dropped when its own b random bits, read as a number, are below k, so the mask has exactly
the distribution of ``nn.Dropout``'s. The comparison runs on 64 elements at a time (bit planes of
64-bit words) and numpy unpacks the result; on a CPU this is several times faster than one draw per
element, which matters for the 2048-d auxiliary input. Other rates, and other devices, draw one
uniform number per element.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

MAX_BITS = 8


def lowest_terms(p: float) -> tuple[int, int] | None:
    """``(k, b)`` with p = k / 2^b and b ≤ 8 as small as possible, or None when p·256 is not whole."""
    levels = p * 2**MAX_BITS
    if abs(levels - round(levels)) >= 1e-9:
        return None
    k, b = round(levels), MAX_BITS
    while b > 0 and k % 2 == 0:
        k, b = k // 2, b - 1
    return k, b


def at_least(planes: np.ndarray, k: int) -> np.ndarray:
    """Per bit position, whether the number whose bit i is ``planes[i]`` is ≥ k (planes: (b, words) int64)."""
    equal = np.full_like(planes[0], -1)
    greater = np.zeros_like(planes[0])
    for i in reversed(range(len(planes))):
        if k >> i & 1:
            equal &= planes[i]
        else:
            greater |= equal & planes[i]
            equal &= ~planes[i]
    return greater | equal


class BitDropout(nn.Module):
    """Zero each element with probability ``p`` in training, scale the rest by 1/(1−p)."""

    def __init__(self, p: float) -> None:
        super().__init__()
        if not 0.0 <= p < 1.0:
            raise ValueError(f"dropout rate must be in [0, 1), got {p}")
        self.p = p
        self.fraction = lowest_terms(p)

    def mask(self, shape: tuple[int, ...], like: torch.Tensor) -> torch.Tensor | None:
        """A multiplier of ``shape`` (0 or 1/(1−p), the dtype and device of ``like``); None when off."""
        if not self.training or self.p == 0.0:
            return None
        if self.fraction is None or like.device.type != "cpu":
            keep = torch.rand(shape, device=like.device) >= self.p
            return keep.to(like.dtype).mul_(1.0 / (1.0 - self.p))
        k, b = self.fraction
        n = math.prod(shape)
        planes = torch.empty((b, (n + 63) // 64), dtype=torch.int64).random_(-(2**63), None)
        bits = np.unpackbits(at_least(planes.numpy(), k).view(np.uint8), count=n, bitorder="little")
        return torch.from_numpy(bits).view(shape).to(like.dtype).mul_(1.0 / (1.0 - self.p))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        mask = self.mask(tuple(x.shape), x)
        return x if mask is None else x * mask

    def extra_repr(self) -> str:
        return f"p={self.p}"
