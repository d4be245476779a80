"""The demo world's hidden preference model: a utility per task, class and instance attribute.

An object is usable for a task when its utility exceeds :data:`BARE_HANDS` (better than doing it
with one's bare body); it is preferred when it is usable and no object of the same image is better
by more than :data:`TIE_MARGIN` (the annotation policy: first find every usable object, then pick
all for which no better one is present).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

TIE_MARGIN = 0.12
BARE_HANDS = 0.0
UNUSABLE = -math.inf


@dataclass(frozen=True)
class Instance:
    """One object's hidden attributes: COCO class name, relative size (1 = typical), material, state."""

    category: str
    size: float = 1.0
    material: str = ""
    state: str = "intact"  # or "damaged" (drawn with a crack)


@dataclass(frozen=True)
class ClassUtility:
    """A class's utility for one task: base value, material adjustments and a size slope."""

    base: float
    materials: tuple[tuple[str, float], ...] = ()
    size_slope: float = 0.0

    def of(self, obj: Instance) -> float:
        """Utility of an intact instance of this class."""
        return self.base + dict(self.materials).get(obj.material, 0.0) + self.size_slope * (obj.size - 1.0)


@dataclass(frozen=True)
class TaskPreferences:
    """The hidden preferences of one task; ``damage`` is the utility change of a damaged object
    (``-inf``: a damaged object is unusable for the task, e.g. a cracked cup cannot hold water)."""

    classes: dict[str, ClassUtility]
    damage: float

    def utility(self, obj: Instance) -> float:
        """Utility of ``obj`` for this task; ``-inf`` for classes that cannot serve it."""
        spec = self.classes.get(obj.category)
        if spec is None:
            return UNUSABLE
        value = spec.of(obj)
        if obj.state == "damaged":
            value += self.damage
        return value


def _u(base: float, size: float = 0.0, **materials: float) -> ClassUtility:
    return ClassUtility(base, tuple(sorted(materials.items())), size)


_METAL_NOT_PLASTIC = {"metal": 0.15, "plastic": -0.5}

PREFERENCES: dict[int, TaskPreferences] = {
    1: TaskPreferences({  # step on something: sturdy, stable, not too soft
        "chair": _u(1.0, 0.6, wood=0.225, metal=0.075, plastic=-0.45),
        "couch": _u(0.6, 0.2, leather=0.075),
        "dining table": _u(0.55, 0.0, glass=-0.675),
        "bench": _u(0.55, 0.2, stone=-0.3),
        "toilet": _u(0.35),
        "bed": _u(0.3, -0.2),
    }, damage=UNUSABLE),
    2: TaskPreferences({  # sit comfortably
        "couch": _u(1.0, 0.4, leather=0.075),
        "bed": _u(0.85, 0.2),
        "chair": _u(0.7, 0.4, wood=0.0, metal=-0.3, plastic=-0.225),
        "bench": _u(0.5, 0.2, stone=-0.375, metal=-0.15),
        "toilet": _u(0.2),
    }, damage=-0.45),
    3: TaskPreferences({  # place flowers: a container that holds water and looks good
        "vase": _u(1.0, 0.6, glass=0.15),
        "bottle": _u(0.55, 0.4, glass=0.225, plastic=-0.15),
        "cup": _u(0.5, 0.4, glass=0.15, plastic=-0.15),
        "wine glass": _u(0.45, 0.4, plastic=-0.225),
        "bowl": _u(0.25, 0.0),
    }, damage=UNUSABLE),
    4: TaskPreferences({  # get potatoes out of fire: long, heat tolerant, protects the hand
        "baseball bat": _u(0.85, 0.6, metal=0.15),
        "tennis racket": _u(0.8, 0.4, metal=0.225, wood=-0.15),
        "skis": _u(0.75, 0.4),
        "baseball glove": _u(0.75, 0.0),
        "skateboard": _u(0.55, 0.2),
        "snowboard": _u(0.55, 0.2),
        "surfboard": _u(0.5, 0.2, foam=-0.225),
        "umbrella": _u(0.5, 0.4),
        "fork": _u(0.5, 0.6, plastic=-1.35),
        "spoon": _u(0.45, 0.6, plastic=-1.35, wood=0.075),
        "knife": _u(0.4, 0.6, plastic=-1.35),
        "frisbee": _u(0.25, 0.0),
        "bottle": _u(0.2, 0.2, plastic=-0.75),
        "wine glass": _u(0.15, 0.0),
    }, damage=-0.2),
    5: TaskPreferences({  # water plant: carry water from the tap
        "bottle": _u(1.0, 0.6, plastic=0.15),
        "cup": _u(0.75, 0.6),
        "vase": _u(0.55, 0.4),
        "bowl": _u(0.5, 0.4),
        "wine glass": _u(0.4, 0.2, plastic=0.075),
    }, damage=UNUSABLE),
    6: TaskPreferences({  # get lemon out of hot tea
        "spoon": _u(1.0, -0.2, metal=0.15, plastic=-0.225),
        "fork": _u(0.8, -0.2, plastic=-0.375),
        "knife": _u(0.55, -0.2, plastic=-0.225),
        "scissors": _u(0.35),
        "toothbrush": _u(0.3),
        "banana": _u(0.3),
        "cup": _u(0.2, -0.2),
        "wine glass": _u(0.15),
        "bottle": _u(0.15),
    }, damage=-0.2),
    7: TaskPreferences({  # dig hole: something flat and rigid
        "snowboard": _u(0.9, 0.4),
        "skateboard": _u(0.8, 0.2),
        "skis": _u(0.8, 0.4, wood=-0.15),
        "surfboard": _u(0.7, 0.2, foam=-0.3),
        "tennis racket": _u(0.6, 0.2, wood=-0.15),
        "frisbee": _u(0.55, 0.4),
        "baseball bat": _u(0.5, 0.2),
        "baseball glove": _u(0.2),
    }, damage=-0.3),
    8: TaskPreferences({  # open a bottle of beer: a hard thin edge
        "knife": _u(1.0, 0.0, **_METAL_NOT_PLASTIC),
        "scissors": _u(0.9),
        "fork": _u(0.75, 0.0, **_METAL_NOT_PLASTIC),
        "spoon": _u(0.6, 0.0, metal=0.075, wood=-0.45, plastic=-0.6),
        "dining table": _u(0.5, 0.0, wood=0.15, glass=-0.9),
        "bench": _u(0.45, 0.0, metal=0.3, stone=0.15),
        "chair": _u(0.4, 0.0, metal=0.15, plastic=-0.75),
    }, damage=0.0),
    9: TaskPreferences({  # open parcel: a blade
        "scissors": _u(1.0),
        "knife": _u(1.0, 0.0, metal=0.075, plastic=-0.45),
        "fork": _u(0.5, 0.0, plastic=-0.15),
        "spoon": _u(0.25),
        "toothbrush": _u(0.1),
    }, damage=-0.2),
    10: TaskPreferences({  # serve wine
        "wine glass": _u(1.0, 0.2, glass=0.15, plastic=-0.375),
        "cup": _u(0.6, 0.0, glass=0.3, plastic=-0.225),
        "bowl": _u(0.25),
        "bottle": _u(0.15, 0.0, plastic=-0.45),
    }, damage=UNUSABLE),
    11: TaskPreferences({  # pour sugar: scoop and pour
        "spoon": _u(1.0, 0.0),
        "cup": _u(0.7, -0.4, plastic=0.075),
        "bowl": _u(0.45, -0.4),
        "bottle": _u(0.5, 0.0, plastic=0.15, glass=-0.15),
        "wine glass": _u(0.4),
        "knife": _u(0.35),
        "fork": _u(0.2),
    }, damage=-0.3),
    12: TaskPreferences({  # smear butter
        "knife": _u(1.0, -0.2, metal=0.15, plastic=-0.15),
        "spoon": _u(0.6, -0.2, wood=-0.15),
        "fork": _u(0.45, 0.0),
        "scissors": _u(0.3),
        "toothbrush": _u(0.2),
    }, damage=-0.3),
    13: TaskPreferences({  # extinguish fire: carry as much water as possible
        "vase": _u(0.9, 1.0),
        "bowl": _u(0.85, 1.0, metal=0.075),
        "bottle": _u(0.8, 1.0, plastic=-0.15),
        "cup": _u(0.6, 0.8),
        "wine glass": _u(0.4, 0.4),
    }, damage=UNUSABLE),
    14: TaskPreferences({  # pound carpet
        "tennis racket": _u(1.0, 0.4, metal=0.075),
        "baseball bat": _u(0.9, 0.4),
        "skis": _u(0.55, 0.2),
        "umbrella": _u(0.55, 0.2),
        "snowboard": _u(0.5, 0.0),
        "skateboard": _u(0.5, 0.0),
        "surfboard": _u(0.45, 0.0),
        "baseball glove": _u(0.35),
        "frisbee": _u(0.3),
    }, damage=-0.2),
}


def utility(task: int, obj: Instance) -> float:
    """Hidden utility of ``obj`` for ``task`` (``-inf``: cannot serve the task; people and animals always)."""
    return PREFERENCES[task].utility(obj)


def candidate_classes(task: int) -> frozenset[str]:
    """Class names that can serve ``task`` at all."""
    return frozenset(PREFERENCES[task].classes)


def preferred(task: int, objects: Sequence[Instance]) -> list[bool]:
    """Which objects of one image a careful annotator picks: usable and with no clearly better one present."""
    values = [utility(task, o) for o in objects]
    best = max(values, default=UNUSABLE)
    return [v > BARE_HANDS and v >= best - TIE_MARGIN for v in values]


def decision_gap(task: int, objects: Sequence[Instance]) -> list[float]:
    """How much each object's utility would have to change to flip its choice (``inf``: unusable class).

    The boundary of object i is ``max(BARE_HANDS, best other utility - TIE_MARGIN)``; annotators err
    more often on objects close to it.
    """
    values = [utility(task, o) for o in objects]
    gaps = []
    for i, v in enumerate(values):
        others = [w for j, w in enumerate(values) if j != i]
        threshold = max(BARE_HANDS, max(others, default=UNUSABLE) - TIE_MARGIN)
        gaps.append(abs(v - threshold) if math.isfinite(v) else math.inf)
    return gaps
