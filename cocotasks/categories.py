"""The 80 COCO object classes (2014 ids, names, supercategories), shipped as package data."""

from __future__ import annotations

import functools
import json
from importlib import resources

NUM_CLASS_SLOTS = 90  # COCO ids run 1..90 with gaps; one-hot vectors use slot id-1


@functools.cache
def coco_categories() -> tuple[dict, ...]:
    """Return the COCO categories as dicts with ``id``, ``name`` and ``supercategory``."""
    text = resources.files("cocotasks").joinpath("data/coco_categories.json").read_text()
    return tuple(json.loads(text))


@functools.cache
def category_by_id() -> dict[int, dict]:
    """Map COCO category id to its category dict."""
    return {c["id"]: c for c in coco_categories()}


@functools.cache
def category_id_by_name() -> dict[str, int]:
    """Map COCO class name (e.g. ``"wine glass"``) to its id."""
    return {c["name"]: c["id"] for c in coco_categories()}


def supercategory_of(category_id: int) -> str:
    """Return the supercategory of a COCO class id."""
    return category_by_id()[category_id]["supercategory"]


def supercategories() -> list[str]:
    """All COCO supercategories in first-seen order."""
    return list(dict.fromkeys(c["supercategory"] for c in coco_categories()))
