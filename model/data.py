"""Training batches of a :class:`~cocotasks.split.SplitData`: many whole images, pad-free, with segment ids.

:func:`iter_batches` cuts a split into batches of ``images_per_batch`` images (shuffled and capped per
image for training); each :class:`Batch` concatenates the images' objects and says in ``segments``
which image each object belongs to.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import torch

from cocotasks.split import SplitData


@dataclass
class Batch:
    """Objects of several images concatenated; ``segments`` says which image (0..n_images-1) each is;
    ``image_phi`` ``(n_images, D)`` the images' whole-image vectors (None when the split has none)."""

    rows: torch.Tensor
    segments: torch.Tensor
    n_images: int
    classes: torch.Tensor
    boxes: torch.Tensor
    scores: torch.Tensor
    labels: torch.Tensor
    member: torch.Tensor
    phi: torch.Tensor | None = None
    crops: torch.Tensor | None = None
    image_phi: torch.Tensor | None = None

    def to(self, device: str | torch.device) -> Batch:
        """The batch with every tensor on ``device``."""
        moved = {k: v.to(device) if isinstance(v, torch.Tensor) else v for k, v in self.__dict__.items()}
        return Batch(**moved)


def _object_rows(data: SplitData, images: np.ndarray, max_objects: int | None,
                 rng: np.random.Generator | None, replace: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Object rows of ``images`` (in order) and their segment ids, optionally capped per image: an image
    over the cap keeps ``max_objects`` of its objects drawn with ``rng`` (``replace``: with replacement, so
    an object may come twice, as the authors' sampler; without ``rng``: its first ones)."""
    offsets = data.offsets
    starts, counts = offsets[images], offsets[images + 1] - offsets[images]
    segments = np.repeat(np.arange(len(images)), counts)
    within = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    rows = starts[segments] + within
    if max_objects is None or not (counts > max_objects).any():
        return rows, segments
    kept = []
    for k, (start, count) in enumerate(zip(starts, counts, strict=True)):
        if count <= max_objects:
            chosen = np.arange(count)
        elif rng is None:
            chosen = np.arange(max_objects)
        else:
            chosen = np.sort(rng.choice(count, size=max_objects, replace=replace))
        kept.append((start + chosen, np.full(len(chosen), k)))
    return np.concatenate([r for r, _ in kept]), np.concatenate([s for _, s in kept])


def make_batch(data: SplitData, images: np.ndarray, max_objects_per_image: int | None = None,
               rng: np.random.Generator | None = None, replace: bool = False) -> Batch:
    """Build the batch of the given image rows (with at most ``max_objects_per_image`` objects each, drawn
    with replacement when ``replace``)."""
    rows, segments = _object_rows(data, np.asarray(images, dtype=np.int64), max_objects_per_image, rng, replace)
    phi = image_phi = None
    if data.features is not None:
        phi = torch.from_numpy(np.asarray(data.features[data.feature_rows[rows]], dtype=np.float32))
    if data.image_features is not None:
        image_rows = data.image_feature_rows[np.asarray(images, dtype=np.int64)]
        image_phi = torch.from_numpy(np.asarray(data.image_features[image_rows], dtype=np.float32))
    return Batch(
        rows=torch.from_numpy(rows), segments=torch.from_numpy(segments), n_images=len(images),
        classes=torch.from_numpy(data.class_ids[rows] - 1), boxes=torch.from_numpy(data.boxes[rows]),
        scores=torch.from_numpy(data.scores[rows]), labels=torch.from_numpy(data.labels[rows]),
        member=torch.from_numpy(data.member[rows]), phi=phi, image_phi=image_phi)


def iter_batches(data: SplitData, images_per_batch: int, shuffle: bool = False, seed: int | None = None,
                 max_objects_per_image: int | None = None, replace: bool = False) -> Iterator[Batch]:
    """Yield batches of ``images_per_batch`` whole images (shuffled and subsampled with ``seed``; ``replace``:
    the cap draws with replacement)."""
    rng = np.random.default_rng(seed) if seed is not None else None
    order = np.arange(data.n_images)
    if shuffle:
        order = (rng or np.random.default_rng()).permutation(data.n_images)
    for start in range(0, data.n_images, images_per_batch):
        yield make_batch(data, order[start:start + images_per_batch], max_objects_per_image, rng, replace)
