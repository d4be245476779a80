"""COCO segmentations (polygons or RLE) as overlays: polygon outlines for browsers, binary masks for figures."""

from __future__ import annotations

import numbers
from collections.abc import Sequence

import cv2
import numpy as np
from pycocotools import mask as mask_utils


class MaskError(ValueError):
    """A segmentation that cannot be drawn: malformed polygons or RLE."""


def display_polygons(segmentation: object, height: int, width: int) -> list[list[float]]:
    """Outlines ``[[x0, y0, x1, y1, ...], ...]`` of a COCO segmentation, in image pixels.

    Polygons are checked and kept (rounded to 0.1 px); RLE (compressed or not) is decoded and its
    outer contours traced. A malformed segmentation raises :class:`MaskError`.
    """
    if isinstance(segmentation, list):
        return _checked_polygons(segmentation)
    if isinstance(segmentation, dict):
        return _rle_polygons(segmentation, height, width)
    raise MaskError(f"expected a list of polygons or an RLE object, got {type(segmentation).__name__}")


def _checked_polygons(polygons: list) -> list[list[float]]:
    if not polygons:
        raise MaskError("empty list of polygons")
    out = []
    for k, poly in enumerate(polygons):
        if not isinstance(poly, list) or len(poly) < 6 or len(poly) % 2:
            raise MaskError(f"polygon {k} must be a flat list of at least 3 x, y pairs")
        if not all(isinstance(v, numbers.Real) and not isinstance(v, bool) and np.isfinite(v) for v in poly):
            raise MaskError(f"polygon {k} holds a value that is not a finite number")
        out.append([round(float(v), 1) for v in poly])
    return out


def binary_mask(segmentation: object, height: int, width: int) -> np.ndarray:
    """The ``(height, width)`` uint8 0/1 mask of a COCO segmentation (polygons or RLE), checked as above."""
    if isinstance(segmentation, list):
        polygons = _checked_polygons(segmentation)
        return mask_utils.decode(mask_utils.merge(mask_utils.frPyObjects(polygons, height, width)))
    if isinstance(segmentation, dict):
        return _decoded_rle(segmentation, height, width)
    raise MaskError(f"expected a list of polygons or an RLE object, got {type(segmentation).__name__}")


def _decoded_rle(rle: dict, height: int, width: int) -> np.ndarray:
    size, counts = rle.get("size"), rle.get("counts")
    if not (isinstance(size, list) and len(size) == 2 and all(isinstance(v, int) for v in size)):
        raise MaskError("RLE size must be [height, width]")
    if size != [height, width]:
        raise MaskError(f"RLE size {size} differs from the image size [{height}, {width}]")
    try:
        if isinstance(counts, list):
            if sum(counts) != height * width or any(not isinstance(c, int) or c < 0 for c in counts):
                raise MaskError("uncompressed RLE counts must be non-negative integers summing to height × width")
            encoded = mask_utils.frPyObjects(rle, height, width)
        elif isinstance(counts, str | bytes):
            encoded = {"size": size, "counts": counts.encode() if isinstance(counts, str) else counts}
        else:
            raise MaskError("RLE counts must be a list or a string")
        binary = mask_utils.decode(encoded)
    except MaskError:
        raise
    except Exception as exc:  # pycocotools raises assorted errors on corrupt strings
        raise MaskError(f"cannot decode RLE ({exc})") from None
    if binary.shape[:2] != (height, width):
        raise MaskError(f"RLE decodes to a {binary.shape[0]}×{binary.shape[1]} mask, not {height}×{width}")
    return binary


def outer_contours(mask: np.ndarray) -> Sequence[np.ndarray]:
    """OpenCV outer contours (simple chain) of a 0/1 mask."""
    contours, _ = cv2.findContours(np.ascontiguousarray(mask, dtype=np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_SIMPLE)
    return contours


def _rle_polygons(rle: dict, height: int, width: int) -> list[list[float]]:
    out = []
    for contour in outer_contours(_decoded_rle(rle, height, width)):
        if len(contour) < 3:
            continue
        approx = cv2.approxPolyDP(contour, 0.7, True) if len(contour) > 40 else contour
        if len(approx) >= 3:
            out.append([round(float(v) + 0.5, 1) for v in approx.reshape(-1)])
    if not out:
        raise MaskError("RLE mask is empty")
    return out
