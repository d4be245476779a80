"""The four sampling strata of paper §3, the per-image classes behind them, and quotas from a mix."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from cocotasks.io.errors import CocoTasksError
from cocotasks.sampling.pool import ImagePool

# Strata in drawing order. Stratum k < 3 takes the images of class k below; the last one draws
# uniformly from the pool images not drawn yet.
STRATA = ("several_categories", "one_category_several_instances", "single_instance", "random")
DEFAULT_MIX = (0.4, 0.4, 0.1, 0.1)

# What an image is, relative to one task (non-crowd objects of the task's useful classes only).
SEVERAL_CATEGORIES, ONE_CATEGORY_SEVERAL_INSTANCES, SINGLE_INSTANCE, NO_USEFUL_OBJECT = 0, 1, 2, 3
IMAGE_CLASSES = ("several_categories", "one_category_several_instances", "single_instance", "no_useful_object")


def classify_images(pool: ImagePool, useful_category_ids: Iterable[int]) -> np.ndarray:
    """Class code (``SEVERAL_CATEGORIES`` .. ``NO_USEFUL_OBJECT``) of every pool image, as int8."""
    useful = np.isin(pool.pair_category, np.fromiter(useful_category_ids, dtype=np.int64))
    images = pool.pair_image[useful]
    categories = np.bincount(images, minlength=pool.size)
    instances = np.bincount(images, weights=pool.pair_count[useful], minlength=pool.size)
    classes = np.full(pool.size, NO_USEFUL_OBJECT, dtype=np.int8)
    classes[categories == 1] = SINGLE_INSTANCE
    classes[(categories == 1) & (instances >= 2)] = ONE_CATEGORY_SEVERAL_INSTANCES
    classes[categories >= 2] = SEVERAL_CATEGORIES
    return classes


def parse_mix(text: str) -> tuple[float, ...]:
    """Parse ``"0.4,0.4,0.1,0.1"`` into a checked mix (see :func:`check_mix`)."""
    try:
        mix = tuple(float(part) for part in text.split(","))
    except ValueError:
        raise CocoTasksError(f"--mix: expected four comma-separated numbers, got {text!r}") from None
    return check_mix(mix)


def check_mix(mix: Sequence[float]) -> tuple[float, ...]:
    """A mix is four finite, non-negative shares (one per stratum) summing to 1."""
    mix = tuple(float(m) for m in mix)
    if len(mix) != len(STRATA):
        raise CocoTasksError(f"--mix: expected {len(STRATA)} shares ({', '.join(STRATA)}), got {len(mix)}")
    if any(not math.isfinite(m) or m < 0 for m in mix):
        raise CocoTasksError(f"--mix: shares must be finite and non-negative, got {list(mix)}")
    if abs(sum(mix) - 1.0) > 1e-6:
        raise CocoTasksError(f"--mix: shares must sum to 1, got {list(mix)} (sum {sum(mix):g})")
    return mix


def stratum_quotas(per_task: int, mix: Sequence[float]) -> list[int]:
    """Split ``per_task`` images over the strata by largest remainder (ties go to the earlier stratum)."""
    total = sum(mix)
    exact = [per_task * m / total for m in mix]
    quotas = [math.floor(x + 1e-9) for x in exact]
    by_remainder = sorted(range(len(mix)), key=lambda k: (-(exact[k] - quotas[k]), k))
    for k in by_remainder[: per_task - sum(quotas)]:
        quotas[k] += 1
    return quotas
