"""The demo world's object classes: real COCO ids, silhouettes, sizes, materials and scene themes."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

from cocotasks.categories import category_id_by_name

# Materials: BGR base colour (OpenCV order) and the texture drawn over it.
MATERIALS: dict[str, tuple[tuple[int, int, int], str]] = {
    "wood": ((40, 90, 150), "stripes"),
    "metal": ((170, 165, 160), "sheen"),
    "plastic": ((60, 60, 220), "flat"),
    "glass": ((215, 225, 170), "glass"),
    "ceramic": ((235, 240, 245), "flat"),
    "fabric": ((70, 50, 170), "noise"),
    "leather": ((30, 45, 85), "noise"),
    "stone": ((140, 140, 135), "noise"),
    "foam": ((60, 190, 230), "flat"),
    "fruit": ((40, 215, 235), "flat"),
    "fur": ((70, 110, 150), "noise"),
    "skin": ((120, 160, 210), "flat"),
    "screen": ((40, 35, 30), "flat"),
    "paper": ((200, 170, 120), "stripes"),
    "plant": ((60, 150, 60), "noise"),
}


@dataclass(frozen=True)
class ObjectClass:
    """How one COCO class looks in the demo world.

    ``polygon`` is the silhouette in unit-box coordinates (x right, y down); ``box`` the nominal
    width and height in pixels for a 224-pixel image; ``materials`` the possible materials with
    their probabilities; ``kind`` is ``"tool"`` (usable for some task), ``"neutral"`` (never usable)
    or ``"distractor"`` (people and animals: never to be chosen).
    """

    name: str
    polygon: tuple[tuple[float, float], ...]
    box: tuple[float, float]
    materials: tuple[tuple[str, float], ...]
    kind: str = "tool"
    placement: str = "floor"  # "floor" (furniture, people), "top" (small items, on a table if any)

    @property
    def category_id(self) -> int:
        """The real COCO category id."""
        return category_id_by_name()[self.name]


def _ellipse(n: int = 16) -> tuple[tuple[float, float], ...]:
    angles = [2 * math.pi * k / n for k in range(n)]
    return tuple((0.5 + 0.5 * math.cos(a), 0.5 + 0.5 * math.sin(a)) for a in angles)


_CLASSES = (
    # furniture and seats
    ObjectClass("chair", ((0.1, 0), (0.25, 0), (0.25, 0.5), (0.95, 0.5), (0.95, 1), (0.8, 1), (0.8, 0.62),
                          (0.25, 0.62), (0.25, 1), (0.1, 1)), (44, 66),
                (("wood", 0.45), ("metal", 0.25), ("plastic", 0.3))),
    ObjectClass("couch", ((0.1, 0), (0.9, 0), (0.9, 0.35), (1, 0.35), (1, 0.9), (0.95, 0.9), (0.95, 1), (0.85, 1),
                          (0.85, 0.9), (0.15, 0.9), (0.15, 1), (0.05, 1), (0.05, 0.9), (0, 0.9), (0, 0.35),
                          (0.1, 0.35)), (110, 58), (("fabric", 0.6), ("leather", 0.4))),
    ObjectClass("bench", ((0, 0), (1, 0), (1, 0.15), (0.95, 0.15), (0.95, 0.45), (1, 0.45), (1, 0.6), (0.92, 0.6),
                          (0.92, 1), (0.82, 1), (0.82, 0.6), (0.18, 0.6), (0.18, 1), (0.08, 1), (0.08, 0.6),
                          (0, 0.6), (0, 0.45), (0.05, 0.45), (0.05, 0.15), (0, 0.15)), (100, 46),
                (("wood", 0.6), ("metal", 0.25), ("stone", 0.15))),
    ObjectClass("dining table", ((0, 0), (1, 0), (1, 0.15), (0.92, 0.15), (0.92, 1), (0.82, 1), (0.82, 0.15),
                                 (0.18, 0.15), (0.18, 1), (0.08, 1), (0.08, 0.15), (0, 0.15)), (120, 60),
                (("wood", 0.7), ("glass", 0.3))),
    ObjectClass("bed", ((0, 0), (0.1, 0), (0.1, 0.45), (1, 0.45), (1, 1), (0.93, 1), (0.93, 0.85), (0.07, 0.85),
                        (0.07, 1), (0, 1)), (130, 62), (("fabric", 0.7), ("wood", 0.3))),
    ObjectClass("toilet", ((0.05, 0), (0.45, 0), (0.45, 0.45), (0.95, 0.45), (0.95, 0.55), (0.8, 0.75),
                           (0.65, 0.8), (0.7, 1), (0.3, 1), (0.35, 0.8), (0.05, 0.6)), (46, 60), (("ceramic", 1.0),)),
    # containers
    ObjectClass("bottle", ((0.4, 0), (0.6, 0), (0.6, 0.25), (0.85, 0.4), (0.85, 1), (0.15, 1), (0.15, 0.4),
                           (0.4, 0.25)), (18, 52), (("glass", 0.55), ("plastic", 0.45)), placement="top"),
    ObjectClass("cup", ((0.05, 0), (0.75, 0), (0.72, 0.2), (0.95, 0.25), (0.95, 0.6), (0.7, 0.7), (0.65, 1),
                        (0.15, 1)), (26, 26), (("ceramic", 0.5), ("plastic", 0.25), ("glass", 0.25)),
                placement="top"),
    ObjectClass("wine glass", ((0.1, 0), (0.9, 0), (0.85, 0.35), (0.55, 0.55), (0.55, 0.9), (0.85, 0.95),
                               (0.85, 1), (0.15, 1), (0.15, 0.95), (0.45, 0.9), (0.45, 0.55), (0.15, 0.35)),
                (20, 40), (("glass", 0.75), ("plastic", 0.25)), placement="top"),
    ObjectClass("bowl", ((0, 0), (1, 0), (0.9, 0.55), (0.7, 0.8), (0.7, 1), (0.3, 1), (0.3, 0.8), (0.1, 0.55)),
                (40, 22), (("ceramic", 0.5), ("wood", 0.25), ("metal", 0.25)), placement="top"),
    ObjectClass("vase", ((0.3, 0), (0.7, 0), (0.65, 0.15), (0.95, 0.5), (0.8, 0.9), (0.65, 1), (0.35, 1),
                         (0.2, 0.9), (0.05, 0.5), (0.35, 0.15)), (28, 46), (("ceramic", 0.6), ("glass", 0.4)),
                placement="top"),
    # cutlery and small tools
    ObjectClass("knife", ((0, 0.3), (0.35, 0.3), (0.4, 0.1), (1, 0.2), (0.95, 0.7), (0.4, 0.9), (0.35, 0.7),
                          (0, 0.7)), (48, 10), (("metal", 0.75), ("plastic", 0.25)), placement="top"),
    ObjectClass("fork", ((0, 0.4), (0.55, 0.4), (0.65, 0.05), (1, 0.05), (1, 0.25), (0.75, 0.25), (0.75, 0.42),
                         (1, 0.42), (1, 0.58), (0.75, 0.58), (0.75, 0.75), (1, 0.75), (1, 0.95), (0.65, 0.95),
                         (0.55, 0.6), (0, 0.6)), (44, 12), (("metal", 0.75), ("plastic", 0.25)), placement="top"),
    ObjectClass("spoon", ((0, 0.4), (0.55, 0.35), (0.65, 0.05), (0.85, 0), (1, 0.2), (1, 0.8), (0.85, 1),
                          (0.65, 0.95), (0.55, 0.65), (0, 0.6)), (42, 12),
                (("metal", 0.6), ("wood", 0.2), ("plastic", 0.2)), placement="top"),
    ObjectClass("scissors", ((0, 0), (0.3, 0.1), (0.45, 0.4), (1, 0.45), (1, 0.55), (0.45, 0.6), (0.3, 0.9),
                             (0, 1), (0.1, 0.5)), (40, 20), (("metal", 1.0),), placement="top"),
    ObjectClass("toothbrush", ((0, 0.45), (0.75, 0.45), (0.75, 0), (1, 0), (1, 0.62), (0, 0.62)), (40, 10),
                (("plastic", 1.0),), placement="top"),
    ObjectClass("banana", ((0, 0.1), (0.1, 0), (0.3, 0.5), (0.6, 0.7), (1, 0.65), (0.95, 0.8), (0.6, 1),
                           (0.25, 0.85), (0.05, 0.45)), (36, 18), (("fruit", 1.0),), placement="top"),
    # sports equipment and other long things
    ObjectClass("skis", ((0.2, 0), (0.8, 0.05), (0.7, 1), (0.3, 1)), (12, 96), (("plastic", 0.6), ("wood", 0.4))),
    ObjectClass("surfboard", ((0.5, 0), (0.8, 0.15), (1, 0.5), (0.85, 0.9), (0.5, 1), (0.15, 0.9), (0, 0.5),
                              (0.2, 0.15)), (30, 96), (("foam", 0.6), ("wood", 0.4))),
    ObjectClass("snowboard", ((0.15, 0), (0.85, 0), (1, 0.08), (1, 0.92), (0.85, 1), (0.15, 1), (0, 0.92),
                              (0, 0.08)), (24, 84), (("plastic", 0.6), ("wood", 0.4))),
    ObjectClass("skateboard", ((0, 0.2), (0.1, 0), (0.9, 0), (1, 0.2), (0.9, 0.45), (0.85, 0.45), (0.85, 1),
                               (0.7, 1), (0.7, 0.45), (0.3, 0.45), (0.3, 1), (0.15, 1), (0.15, 0.45), (0.1, 0.45)),
                (60, 16), (("wood", 0.7), ("plastic", 0.3))),
    ObjectClass("tennis racket", ((0.5, 0), (0.85, 0.08), (1, 0.3), (0.85, 0.52), (0.58, 0.6), (0.58, 1),
                                  (0.42, 1), (0.42, 0.6), (0.15, 0.52), (0, 0.3), (0.15, 0.08)), (28, 64),
                (("metal", 0.6), ("wood", 0.4))),
    ObjectClass("baseball bat", ((0.35, 0), (0.65, 0), (0.6, 0.6), (0.55, 0.95), (0.7, 1), (0.3, 1), (0.45, 0.95),
                                 (0.4, 0.6)), (14, 72), (("wood", 0.65), ("metal", 0.35))),
    ObjectClass("baseball glove", ((0.2, 0), (0.4, 0.05), (0.5, 0), (0.7, 0.05), (0.85, 0.2), (1, 0.35),
                                   (0.9, 0.5), (0.85, 0.9), (0.5, 1), (0.15, 0.9), (0, 0.5), (0.05, 0.15)),
                (30, 30), (("leather", 1.0),), placement="top"),
    ObjectClass("frisbee", _ellipse(), (34, 12), (("plastic", 1.0),), placement="top"),
    ObjectClass("umbrella", ((0, 0.4), (0.15, 0.15), (0.5, 0), (0.85, 0.15), (1, 0.4), (0.53, 0.4), (0.53, 0.9),
                             (0.65, 0.9), (0.65, 1), (0.47, 1), (0.47, 0.4)), (70, 66),
                (("fabric", 0.7), ("plastic", 0.3))),
    # never usable: electronics, books, plants
    ObjectClass("tv", ((0, 0), (1, 0), (1, 0.85), (0.6, 0.85), (0.65, 1), (0.35, 1), (0.4, 0.85), (0, 0.85)),
                (64, 46), (("screen", 1.0),), kind="neutral"),
    ObjectClass("laptop", ((0.1, 0), (0.9, 0), (0.9, 0.7), (1, 0.9), (1, 1), (0, 1), (0, 0.9), (0.1, 0.7)),
                (46, 32), (("screen", 1.0),), kind="neutral", placement="top"),
    ObjectClass("book", ((0, 0.1), (0.9, 0), (1, 0.9), (0.1, 1)), (24, 30), (("paper", 1.0),), kind="neutral",
                placement="top"),
    ObjectClass("potted plant", ((0.5, 0), (0.8, 0.1), (1, 0.35), (0.8, 0.55), (0.75, 1), (0.25, 1), (0.2, 0.55),
                                 (0, 0.35), (0.2, 0.1)), (40, 56), (("plant", 1.0),), kind="neutral"),
    # people and animals: never to be chosen
    ObjectClass("person", ((0.35, 0), (0.65, 0), (0.65, 0.18), (0.9, 0.22), (1, 0.55), (0.88, 0.55), (0.8, 0.35),
                           (0.75, 0.55), (0.75, 1), (0.55, 1), (0.5, 0.65), (0.45, 1), (0.25, 1), (0.25, 0.55),
                           (0.2, 0.35), (0.12, 0.55), (0, 0.55), (0.1, 0.22), (0.35, 0.18)), (40, 110),
                (("skin", 1.0),), kind="distractor"),
    ObjectClass("dog", ((0, 0.2), (0.2, 0.1), (0.25, 0.3), (0.9, 0.3), (1, 0.2), (0.95, 0.5), (0.9, 1), (0.8, 1),
                        (0.78, 0.65), (0.3, 0.65), (0.28, 1), (0.18, 1), (0.2, 0.5), (0.05, 0.45)), (64, 42),
                (("fur", 1.0),), kind="distractor"),
    ObjectClass("cat", ((0.05, 0.15), (0.1, 0), (0.15, 0.1), (0.2, 0), (0.27, 0.2), (0.3, 0.4), (0.85, 0.45),
                        (1, 0.1), (1, 0.3), (0.92, 0.6), (0.9, 1), (0.8, 1), (0.78, 0.75), (0.35, 0.75), (0.33, 1),
                        (0.23, 1), (0.2, 0.55), (0.02, 0.4)), (44, 32), (("fur", 1.0),), kind="distractor"),
)

# Scene themes: class name -> sampling weight.
THEMES: dict[str, dict[str, float]] = {
    "dining": {"dining table": 3, "chair": 3, "cup": 3, "bottle": 3, "wine glass": 2.5, "bowl": 2.5, "knife": 2.5,
               "fork": 2.5, "spoon": 2.5, "vase": 1, "banana": 1, "scissors": 0.5, "person": 1.5, "cat": 0.5,
               "laptop": 0.5, "book": 0.5},
    "living": {"couch": 3, "chair": 3, "dining table": 1, "bed": 0.5, "tv": 2, "book": 1.5, "potted plant": 1.5,
               "vase": 1.5, "cup": 1.5, "bottle": 1, "bowl": 0.5, "scissors": 0.5, "person": 1.5, "dog": 1,
               "cat": 1, "laptop": 1, "umbrella": 0.5},
    "bedroom": {"bed": 3, "chair": 2, "couch": 0.5, "book": 1.5, "laptop": 1, "tv": 1, "cup": 1, "bottle": 1,
                "vase": 1, "person": 1, "cat": 1, "toothbrush": 0.3},
    "bathroom": {"toilet": 3, "toothbrush": 2.5, "cup": 2, "bottle": 2, "scissors": 1.5, "vase": 1,
                 "chair": 0.5, "bowl": 0.5, "potted plant": 0.5, "person": 0.5},
    "sports": {"skis": 2, "snowboard": 2, "surfboard": 2, "skateboard": 2, "tennis racket": 2, "baseball bat": 2,
               "baseball glove": 2, "frisbee": 2, "umbrella": 1, "bench": 1.5, "bottle": 1, "person": 3, "dog": 1},
    "picnic": {"bench": 3, "dining table": 1, "bottle": 2, "cup": 2, "wine glass": 1, "bowl": 1, "banana": 2,
               "knife": 1.5, "fork": 1, "spoon": 1, "frisbee": 1.5, "umbrella": 1.5, "chair": 1, "person": 2,
               "dog": 1.5, "baseball glove": 0.5, "book": 0.5},
    "office": {"chair": 3, "dining table": 1.5, "laptop": 2, "book": 2, "scissors": 2, "cup": 2, "bottle": 1.5,
               "potted plant": 1, "tv": 1, "knife": 0.5, "vase": 0.5, "person": 1, "toothbrush": 0.2},
}
THEME_WEIGHTS: dict[str, float] = {"dining": 3, "living": 2, "bedroom": 1, "bathroom": 1, "sports": 2.5,
                                   "picnic": 1.5, "office": 1}
# Background colours (BGR) of wall and floor per theme.
THEME_COLOURS: dict[str, tuple[tuple[int, int, int], tuple[int, int, int]]] = {
    "dining": ((170, 200, 215), (70, 100, 130)),
    "living": ((160, 180, 190), (90, 110, 120)),
    "bedroom": ((200, 190, 200), (100, 110, 130)),
    "bathroom": ((210, 210, 200), (180, 180, 175)),
    "sports": ((225, 190, 150), (80, 150, 90)),
    "picnic": ((230, 200, 160), (70, 160, 100)),
    "office": ((190, 190, 185), (120, 120, 120)),
}
# Crowd regions (iscrowd=1): a packed group of many small instances of one class.
CROWD_CLASSES = ("person", "book", "banana")


@functools.cache
def demo_classes() -> dict[str, ObjectClass]:
    """Every class of the demo world by COCO name."""
    return {c.name: c for c in _CLASSES}
