"""Drawing one task's biased image sample from a pool, with the shortfall rule (``SHORTFALL_RULE``)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cocotasks.catalogue import Task
from cocotasks.io.errors import CocoTasksError
from cocotasks.sampling.pool import ImagePool
from cocotasks.sampling.strata import DEFAULT_MIX, STRATA, check_mix, classify_images, stratum_quotas

SHORTFALL_RULE = (
    "The strata are drawn in order: several_categories, one_category_several_instances, "
    "single_instance, random. A stratum whose pool is smaller than what it must take is taken whole "
    "and the images it lacks are added to the next stratum's quota. The random stratum draws "
    "uniformly from every pool image not drawn yet, so a pool of at least per_task images always "
    "fills the sample."
)


@dataclass(frozen=True)
class StratumDraw:
    """What one stratum of one task held and gave: ``shortfall`` images went on to the next stratum."""

    name: str
    pool: int
    quota: int
    carried_in: int
    taken: int

    @property
    def shortfall(self) -> int:
        """Images this stratum could not give (its quota plus what it received, minus what it took)."""
        return self.quota + self.carried_in - self.taken

    def to_json(self) -> dict:
        """The stratum's figures for the manifest."""
        return {
            "pool": self.pool,
            "quota": self.quota,
            "carried_in": self.carried_in,
            "taken": self.taken,
            "shortfall": self.shortfall,
        }


@dataclass(frozen=True)
class TaskSample:
    """One task's sample: image ids (sorted, no duplicates) and the figures of each stratum."""

    task: Task
    image_ids: np.ndarray
    strata: tuple[StratumDraw, ...]

    def shortfall_messages(self) -> list[str]:
        """One line per stratum that could not fill its quota."""
        lines = []
        for k, s in enumerate(self.strata[:-1]):
            if s.shortfall:
                images = "image" if s.pool == 1 else "images"
                lines.append(
                    f"task {self.task.number} ({self.task.name}): stratum {s.name} holds {s.pool} {images} "
                    f"for a quota of {s.quota + s.carried_in}; {s.shortfall} moved to {STRATA[k + 1]}"
                )
        return lines


def task_rng(seed: int, task_number: int) -> np.random.Generator:
    """The random generator of one task: a function of (seed, task) only."""
    return np.random.default_rng([seed, task_number])


def sample_task_images(
    pool: ImagePool, task: Task, per_task: int, seed: int, mix: Sequence[float] = DEFAULT_MIX
) -> TaskSample:
    """Draw ``per_task`` distinct images of ``pool`` for ``task`` by the mix and the shortfall rule."""
    mix = check_mix(mix)
    if per_task < 1:
        raise CocoTasksError(f"--per-task: expected a positive number of images, got {per_task}")
    if seed < 0:
        raise CocoTasksError(f"--seed: expected a non-negative integer, got {seed}")
    if pool.size < per_task:
        raise CocoTasksError(
            f"{pool.source}: images: the pool holds {pool.size} images, fewer than the {per_task} per task asked for"
        )
    rng = task_rng(seed, task.number)
    classes = classify_images(pool, task.useful_category_ids)
    drawn = np.zeros(pool.size, dtype=bool)
    strata, carry = [], 0
    for k, (name, quota) in enumerate(zip(STRATA, stratum_quotas(per_task, mix), strict=True)):
        candidates = np.flatnonzero(~drawn if name == "random" else classes == k)
        take = min(quota + carry, candidates.size)
        drawn[rng.choice(candidates, size=take, replace=False)] = True
        strata.append(StratumDraw(name, int(candidates.size), quota, carry, int(take)))
        carry = quota + carry - take
    return TaskSample(task, pool.image_ids[drawn], tuple(strata))
