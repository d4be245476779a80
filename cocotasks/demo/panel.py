"""Simulated annotators who vote per object, and the majority and agreement computed from raw votes."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

# Per-task difficulty: scales every annotator's error rate; set so that the agreement of the default world
# lands near the paper's Table 1 (0.86-0.96: pour sugar hardest, serve wine easiest).
TASK_DIFFICULTY = {1: 1.78, 2: 1.1, 3: 1.7, 4: 0.95, 5: 1.84, 6: 1.94, 7: 0.8, 8: 1.39, 9: 1.93, 10: 1.1,
                   11: 2.41, 12: 2.68, 13: 1.13, 14: 0.61}
BORDER_ERROR = 0.3  # extra flip probability of an object right on the decision boundary
BORDER_WIDTH = 0.08  # utility distance over which that extra error fades
STRAY_CLICK = 0.1  # share of the error rate left for objects of classes useless for the task
MAX_FLIP = 0.45


@dataclass(frozen=True)
class Annotator:
    """One simulated annotator: a name (the key of the raw votes) and a base error rate."""

    name: str
    error_rate: float


def make_panel(rng: np.random.Generator, size: int = 5) -> list[Annotator]:
    """A panel of ``size`` annotators with error rates between 1 % and 7 %."""
    rates = rng.uniform(0.01, 0.07, size)
    return [Annotator(f"annotator_{k + 1}", round(float(r), 4)) for k, r in enumerate(rates)]


def flip_probability(annotator: Annotator, task: int, gap: float, distractor: bool) -> float:
    """Chance that ``annotator`` votes against the hidden truth on one object.

    People and animals are never picked (trained annotators follow the policy); objects of a useless
    class are picked by a rare stray click; usable objects close to the decision boundary are hard.
    """
    if distractor:
        return 0.0
    base = annotator.error_rate * TASK_DIFFICULTY.get(task, 1.0)
    if math.isinf(gap):
        return base * STRAY_CLICK
    return min(MAX_FLIP, base + BORDER_ERROR * math.exp(-gap / BORDER_WIDTH))


def cast_votes(rng: np.random.Generator, panel: Sequence[Annotator], task: int, ann_ids: Sequence[int],
               truth: Sequence[bool], gaps: Sequence[float], distractor: Sequence[bool]) -> dict[str, dict[int, int]]:
    """Every annotator's 0/1 vote on every votable object of one image: ``{annotator: {ann_id: vote}}``."""
    votes: dict[str, dict[int, int]] = {}
    for annotator in panel:
        flips = rng.random(len(ann_ids))
        votes[annotator.name] = {
            int(a): int(bool(t) != bool(f < flip_probability(annotator, task, g, d)))
            for a, t, g, d, f in zip(ann_ids, truth, gaps, distractor, flips, strict=True)
        }
    return votes


def _tally(image_votes: Mapping[str, Mapping[int, int]]) -> tuple[dict[int, int], dict[int, int]]:
    yes: dict[int, int] = {}
    total: dict[int, int] = {}
    for votes in image_votes.values():
        for ann, vote in votes.items():
            yes[ann] = yes.get(ann, 0) + int(vote)
            total[ann] = total.get(ann, 0) + 1
    return yes, total


def majority(image_votes: Mapping[str, Mapping[int, int]]) -> dict[int, int]:
    """Label per object from one image's votes: 1 when more than half of its voters picked it."""
    yes, total = _tally(image_votes)
    return {ann: int(2 * yes[ann] > total[ann]) for ann in total}


def pair_agreement(yes: int, total: int) -> float | None:
    """Probability that two distinct voters agree on an object with ``yes`` of ``total`` votes."""
    if total < 2:
        return None
    no = total - yes
    return (yes * (yes - 1) + no * (no - 1)) / (total * (total - 1))


def task_agreement(task_votes: Mapping[int, Mapping[str, Mapping[int, int]]]) -> float | None:
    """Mean pairwise agreement over every object with at least two votes of one task's images."""
    values = []
    for image_votes in task_votes.values():
        yes, total = _tally(image_votes)
        values += [v for a in total if (v := pair_agreement(yes[a], total[a])) is not None]
    return float(np.mean(values)) if values else None
