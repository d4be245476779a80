"""The ranker's training data (Deep Relative Attributes, as the authors train it): minibatches of pairs.

Within one image and task, every unordered pair of preferred objects counts once with target 0.5,
and every (preferred, not preferred) pair once with target 1; images without a preferred object give
no pair. An epoch shuffles all pairs of the split and cuts them into minibatches of
``pairs_per_step`` (32 in the authors' code); the loss of a step is the mean over its pairs of
BCE(σ(r_i − r_j), target). A minibatch is built as a :class:`PairBatch`: the objects of the images its
pairs come from (so a GGNN ranker would still see each image whole), plus the pairs as positions in it.
The network runs twice per step (:func:`twice`), once for the pairs' first objects and once for their
second, so each side of a pair has its own dropout mask, as in the authors' two-branch ranker.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from cocotasks.model.data import Batch, make_batch
from cocotasks.split import SplitData

TARGET_BOTH_PREFERRED = 0.5
TARGET_PREFERRED_FIRST = 1.0


@dataclass(frozen=True)
class Pairs:
    """Object rows ``first``, ``second`` of the split, task ``column`` and the target of each pair."""

    first: np.ndarray
    second: np.ndarray
    column: np.ndarray
    target: np.ndarray

    def __len__(self) -> int:
        return len(self.first)

    def take(self, index: np.ndarray) -> Pairs:
        """The pairs at ``index``, in that order."""
        return Pairs(self.first[index], self.second[index], self.column[index], self.target[index])


def preference_pairs(data: SplitData) -> Pairs:
    """Every unordered preferred × preferred pair (0.5) and preferred × other pair (1) per image and task."""
    parts: list[tuple[np.ndarray, np.ndarray, int, float]] = []
    offsets = data.offsets
    for column in range(len(data.tasks)):
        for image in range(data.n_images):
            rows = np.arange(offsets[image], offsets[image + 1])
            if not data.member[rows[0], column]:
                continue
            liked = data.labels[rows, column] > 0.5
            good, other = rows[liked], rows[~liked]
            i, j = np.triu_indices(len(good), k=1)
            parts.append((good[i], good[j], column, TARGET_BOTH_PREFERRED))
            parts.append((np.repeat(good, len(other)), np.tile(other, len(good)), column, TARGET_PREFERRED_FIRST))
    parts = [p for p in parts if len(p[0])]
    if not parts:
        empty = np.zeros(0, dtype=np.int64)
        return Pairs(empty, empty, empty, np.zeros(0, dtype=np.float32))
    return Pairs(np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
                 np.concatenate([np.full(len(p[0]), p[2]) for p in parts]),
                 np.concatenate([np.full(len(p[0]), p[3], dtype=np.float32) for p in parts]))


@dataclass
class PairBatch(Batch):
    """A :class:`Batch` of whole images plus pairs as positions in it (``first``, ``second``, ``column``);
    ``images``: the split's rows of its images, in segment order."""

    images: np.ndarray | None = None
    first: torch.Tensor | None = None
    second: torch.Tensor | None = None
    column: torch.Tensor | None = None
    target: torch.Tensor | None = None

    def to(self, device: str | torch.device) -> PairBatch:
        """The batch with every tensor on ``device``."""
        return PairBatch(**{k: v.to(device) if isinstance(v, torch.Tensor) else v for k, v in self.__dict__.items()})


def make_pair_batch(data: SplitData, pairs: Pairs) -> PairBatch:
    """The batch of the images ``pairs`` come from, with the pairs mapped to positions in it."""
    images = np.unique(data.image_index[np.concatenate([pairs.first, pairs.second])])
    batch = make_batch(data, images)
    rows = batch.rows.numpy()
    return PairBatch(**batch.__dict__, images=images, first=torch.from_numpy(np.searchsorted(rows, pairs.first)),
                     second=torch.from_numpy(np.searchsorted(rows, pairs.second)),
                     column=torch.from_numpy(pairs.column.astype(np.int64)), target=torch.from_numpy(pairs.target))


def pair_steps(pairs: Pairs, pairs_per_step: int) -> int:
    """Number of minibatches of an epoch."""
    return -(-len(pairs) // pairs_per_step)


class PairMinibatches:
    """An epoch's minibatches of pairs, by number: all pairs shuffled with ``seed``, ``pairs_per_step`` at a time."""

    def __init__(self, pairs: Pairs, pairs_per_step: int, seed: int) -> None:
        self.pairs, self.step = pairs, pairs_per_step
        self.order = np.random.default_rng(seed).permutation(len(pairs))

    def __len__(self) -> int:
        return pair_steps(self.pairs, self.step)

    def __getitem__(self, k: int) -> Pairs:
        return self.pairs.take(self.order[k * self.step:(k + 1) * self.step])


def iter_pair_batches(data: SplitData, pairs: Pairs, pairs_per_step: int, seed: int) -> Iterator[PairBatch]:
    """The epoch's minibatches (:class:`PairMinibatches`) as batches."""
    minibatches = PairMinibatches(pairs, pairs_per_step, seed)
    for k in range(len(minibatches)):
        yield make_pair_batch(data, minibatches[k])


Outputs = tuple[torch.Tensor, torch.Tensor | None]


def twice(forward: Callable[[nn.Module, Batch], Outputs]) -> Callable[[nn.Module, Batch], Outputs]:
    """``forward`` run two times (two dropout draws), stacked: ``(2, n_objects, n_outputs)`` per head."""
    def run(module: nn.Module, batch: Batch) -> Outputs:
        (main_a, aux_a), (main_b, aux_b) = forward(module, batch), forward(module, batch)
        return torch.stack([main_a, main_b]), None if aux_a is None else torch.stack([aux_a, aux_b])
    return run


def pairwise_loss(logits: torch.Tensor, batch: PairBatch, reduction: str) -> torch.Tensor:
    """BCE of σ(r_first − r_second) against the pair targets: the mean over pairs (``"sum"``: their sum).

    ``logits`` is ``(2, n_objects, n_outputs)`` from :func:`twice`: r_first from the first run, r_second
    from the second.
    """
    difference = logits[0, batch.first, batch.column] - logits[1, batch.second, batch.column]
    losses = F.binary_cross_entropy_with_logits(difference, batch.target.to(logits.dtype), reduction="none")
    return losses.sum() if reduction == "sum" else losses.mean()
