"""Simulated annotators who vote per object (majority and agreement: :mod:`cocotasks.vote_table`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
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
UNRELIABLE_KINDS = ("random", "contrarian")  # clicks each object with probability 1/2; votes the opposite
RANDOM_CLICK = 0.5


@dataclass(frozen=True)
class Annotator:
    """One simulated annotator: a name (the key of the raw votes), a base error rate and a kind.

    ``careful`` annotators err at their rate; a ``random`` clicker chooses each object with probability
    1/2 whatever it is; a ``contrarian`` chooses the opposite of what a careful annotator would.
    """

    name: str
    error_rate: float
    kind: str = "careful"


def make_panel(rng: np.random.Generator, size: int = 5, unreliable: int = 0) -> list[Annotator]:
    """``size`` careful annotators with error rates between 1 % and 7 %, then ``unreliable`` ones.

    The unreliable ones take turns of :data:`UNRELIABLE_KINDS` (a random clicker, a contrarian, ...)
    and are named like the others, so that their names do not give them away.
    """
    rates = rng.uniform(0.01, 0.07, size + unreliable)
    return [Annotator(f"annotator_{k + 1}", round(float(r), 4),
                      "careful" if k < size else UNRELIABLE_KINDS[(k - size) % len(UNRELIABLE_KINDS)])
            for k, r in enumerate(rates)]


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
        if annotator.kind == "random":
            votes[annotator.name] = {int(a): int(f < RANDOM_CLICK) for a, f in zip(ann_ids, flips, strict=True)}
            continue
        opposite = annotator.kind == "contrarian"
        votes[annotator.name] = {
            int(a): int((bool(t) != bool(f < flip_probability(annotator, task, g, d))) != opposite)
            for a, t, g, d, f in zip(ann_ids, truth, gaps, distractor, flips, strict=True)
        }
    return votes
