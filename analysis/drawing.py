"""Overlays drawn into image pixels (OpenCV): chosen objects, faint others, vote counts, scored predictions.

Images are RGB ``uint8`` arrays; every function returns a new array at ``scale`` × the image size.
A COCO box ``[x, y, w, h]`` covers the pixels x … x + w − 1 and y … y + h − 1 (after scaling), and
its outline is drawn on those outermost pixels, ``BOX_THICKNESS`` wide, inwards.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
import pandas as pd

from cocotasks.io.errors import CocoTasksError
from cocotasks.overlays import MaskError, binary_mask, outer_contours

CHOSEN = (44, 160, 44)        # green: the majority's choice, and true positives
FALSE_POSITIVE = (214, 39, 40)
MISSED = (255, 127, 14)
FAINT = (255, 255, 255)
BOX_THICKNESS = 2
MASK_ALPHA = 0.35
FAINT_ALPHA = 0.45
DISPLAY_SIZE = 640  # long side of a drawn image, in pixels


def display_scale(height: int, width: int, target: int = DISPLAY_SIZE) -> float:
    """Factor that brings the image's long side to ``target`` pixels."""
    return target / max(height, width)


def box_corners(bbox: Sequence[float], scale: float = 1.0) -> tuple[tuple[int, int], tuple[int, int]]:
    """First and last pixel (inclusive) covered by a COCO ``[x, y, w, h]`` box at ``scale``."""
    x, y, w, h = (float(v) * scale for v in bbox)
    x0, y0 = round(x), round(y)
    return (x0, y0), (max(x0, round(x + w) - 1), max(y0, round(y + h) - 1))


def _scaled(image: np.ndarray, scale: float) -> np.ndarray:
    if scale == 1.0:
        return image.copy()
    size = (round(image.shape[1] * scale), round(image.shape[0] * scale))
    return cv2.resize(image, size, interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)


def _mask(obj: dict, image_shape: tuple[int, int], out_shape: tuple[int, ...]) -> np.ndarray:
    try:
        mask = binary_mask(obj["segmentation"], *image_shape)
    except MaskError as exc:
        raise CocoTasksError(f"object {obj['id']}: segmentation: {exc}") from None
    if mask.shape != out_shape[:2]:
        mask = cv2.resize(mask, (out_shape[1], out_shape[0]), interpolation=cv2.INTER_NEAREST)
    return mask


def _blend(canvas: np.ndarray, layer: np.ndarray, where: np.ndarray, alpha: float) -> None:
    canvas[where] = (canvas[where] * (1 - alpha) + layer[where] * alpha).astype(np.uint8)


def _faint(canvas: np.ndarray, masks: list[np.ndarray]) -> None:
    layer = np.zeros_like(canvas)
    for mask in masks:
        cv2.drawContours(layer, outer_contours(mask), -1, FAINT, 1)
    _blend(canvas, layer, layer.any(axis=2), FAINT_ALPHA)


def _fill(canvas: np.ndarray, mask: np.ndarray, colour: tuple[int, int, int]) -> None:
    layer = np.empty_like(canvas)
    layer[:] = colour
    _blend(canvas, layer, mask.astype(bool), MASK_ALPHA)
    cv2.drawContours(canvas, outer_contours(mask), -1, colour, 1)


def draw_box(canvas: np.ndarray, bbox: Sequence[float], colour: tuple[int, int, int], scale: float = 1.0) -> None:
    """Outline a COCO box on its outermost pixels, :data:`BOX_THICKNESS` wide, inwards."""
    (x0, y0), (x1, y1) = box_corners(bbox, scale)
    for inset in range(BOX_THICKNESS):
        if x0 + inset > x1 - inset or y0 + inset > y1 - inset:
            break
        cv2.rectangle(canvas, (x0 + inset, y0 + inset), (x1 - inset, y1 - inset), colour, 1)


def draw_label(canvas: np.ndarray, text: str, bbox: Sequence[float], colour: tuple[int, int, int],
               scale: float = 1.0) -> None:
    """White text on a ``colour`` tag at the box's top-left corner (above the box where there is room)."""
    (x0, y0), _ = box_corners(bbox, scale)
    (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.45, 1)
    top = y0 - h - base - 2 if y0 - h - base - 2 >= 0 else y0
    x0 = min(max(x0, 0), max(canvas.shape[1] - w - 4, 0))
    cv2.rectangle(canvas, (x0, top), (x0 + w + 4, top + h + base + 2), colour, cv2.FILLED)
    cv2.putText(canvas, text, (x0 + 2, top + h + 1), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)


def draw_choice(image: np.ndarray, objects: list[dict], votes: dict[int, tuple[int, int]] | None = None,
                scale: float = 1.0) -> np.ndarray:
    """The majority's chosen objects as green masks and boxes, the others as faint outlines.

    With ``votes`` (ann id → (yes, all)), every object with a yes vote is tagged ``yes/all``.
    """
    canvas = _scaled(image, scale)
    shape = image.shape[:2]
    chosen = [o for o in objects if o["category_id"] == 1]
    _faint(canvas, [_mask(o, shape, canvas.shape) for o in objects if o["category_id"] != 1])
    for obj in chosen:
        _fill(canvas, _mask(obj, shape, canvas.shape), CHOSEN)
        draw_box(canvas, obj["bbox"], CHOSEN, scale)
    if votes is not None:
        for obj in objects:
            yes, total = votes.get(obj["id"], (0, 0))
            if yes:
                draw_label(canvas, f"{yes}/{total}", obj["bbox"], CHOSEN if obj["category_id"] == 1 else (90, 90, 90),
                           scale)
    return canvas


OUTCOME_COLOURS = {"tp": CHOSEN, "fp": FALSE_POSITIVE, "ignored": (120, 120, 120)}


def draw_predictions(image: np.ndarray, objects: list[dict], shown: pd.DataFrame, missed: list[int],
                     scale: float = 1.0) -> np.ndarray:
    """Shown predictions as boxes with scores (true positives green, false positives red), missed
    preferred objects as orange masks and boxes, every object as a faint outline."""
    canvas = _scaled(image, scale)
    shape = image.shape[:2]
    _faint(canvas, [_mask(o, shape, canvas.shape) for o in objects])
    by_id = {o["id"]: o for o in objects}
    for ann_id in missed:
        _fill(canvas, _mask(by_id[ann_id], shape, canvas.shape), MISSED)
        draw_box(canvas, by_id[ann_id]["bbox"], MISSED, scale)
    for row in shown.iloc[::-1].itertuples(index=False):  # best last, on top
        colour = OUTCOME_COLOURS[row.outcome]
        draw_box(canvas, row.bbox, colour, scale)
        draw_label(canvas, f"{row.score:.2f}", row.bbox, colour, scale)
    return canvas
