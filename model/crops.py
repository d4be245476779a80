"""Object crops as in SPEC §6: a square around the box centre, 1.2× its longer side, black outside."""

from __future__ import annotations

import math

import cv2
import numpy as np
import torch

CROP_SCALE = 1.2


def square_window(bbox: tuple[float, float, float, float] | np.ndarray,
                  scale: float = CROP_SCALE) -> tuple[int, int, int]:
    """Pixel window ``(x0, y0, side)`` of a box: square about its centre, ``scale`` × the longer side.

    Halves round up; negative sizes count as 0; the side is at least one pixel, so degenerate boxes
    still crop.
    """
    x, y, w, h = (float(v) for v in bbox)
    w, h = max(w, 0.0), max(h, 0.0)
    side = max(1, math.floor(max(w, h) * scale + 0.5))
    x0 = math.floor(x + w / 2 - side / 2 + 0.5)
    y0 = math.floor(y + h / 2 - side / 2 + 0.5)
    return x0, y0, side


def crop_object(image: np.ndarray, bbox: tuple[float, float, float, float] | np.ndarray,
                size: int, scale: float = CROP_SCALE) -> np.ndarray:
    """The ``size``×``size`` crop of ``bbox`` from an HxWx3 uint8 image (outside the image = 0)."""
    x0, y0, side = square_window(bbox, scale)
    height, width = image.shape[:2]
    canvas = np.zeros((side, side, image.shape[2]), dtype=image.dtype)
    ix0, iy0 = max(x0, 0), max(y0, 0)
    ix1, iy1 = min(x0 + side, width), min(y0 + side, height)
    if ix1 > ix0 and iy1 > iy0:
        canvas[iy0 - y0:iy1 - y0, ix0 - x0:ix1 - x0] = image[iy0:iy1, ix0:ix1]
    interpolation = cv2.INTER_AREA if side > size else cv2.INTER_LINEAR
    return cv2.resize(canvas, (size, size), interpolation=interpolation)


def crop_objects(image: np.ndarray, boxes: np.ndarray, size: int) -> torch.Tensor:
    """Crops of all ``boxes`` (n, 4) as a uint8 tensor ``(n, 3, size, size)``."""
    crops = np.stack([crop_object(image, b, size) for b in boxes]) if len(boxes) else \
        np.zeros((0, size, size, 3), dtype=np.uint8)
    return torch.from_numpy(crops).permute(0, 3, 1, 2).contiguous()


def normalise(crops: torch.Tensor, mean: tuple[float, ...], std: tuple[float, ...]) -> torch.Tensor:
    """uint8 crops → float, scaled to [0, 1] and normalised with the weights' mean and std."""
    mean_t = torch.tensor(mean, device=crops.device).view(1, -1, 1, 1)
    std_t = torch.tensor(std, device=crops.device).view(1, -1, 1, 1)
    return (crops.float() / 255.0 - mean_t) / std_t


def read_rgb(path: str) -> np.ndarray | None:
    """Read an image as RGB uint8, None when it cannot be decoded."""
    image = cv2.imread(path, cv2.IMREAD_COLOR)
    return None if image is None else cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
