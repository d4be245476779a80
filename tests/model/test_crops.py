"""Crops: square 1.2× windows about the box centre, black outside the image, any box size."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from cocotasks.model.crops import crop_object, crop_objects, normalise, square_window


def test_square_window_uses_longer_side_and_centre() -> None:
    # box 10..30 x 20..30: centre (20, 25), longer side 20 -> 24
    assert square_window((10, 20, 20, 10)) == (8, 13, 24)


def test_degenerate_and_negative_boxes_get_a_one_pixel_window() -> None:
    assert square_window((5, 5, 0, 0)) == (5, 5, 1)
    assert square_window((5, 5, -3, -2)) == (5, 5, 1)


def test_interior_crop_is_the_resized_window() -> None:
    image = np.arange(40 * 50 * 3, dtype=np.uint8).reshape(40, 50, 3)
    x0, y0, side = square_window((10, 10, 10, 10))  # (9, 9, 12)
    crop = crop_object(image, (10, 10, 10, 10), size=side)
    assert np.array_equal(crop, image[y0:y0 + side, x0:x0 + side])


def test_outside_the_image_is_black() -> None:
    image = np.full((20, 20, 3), 200, dtype=np.uint8)
    crop = crop_object(image, (0, 0, 10, 10), size=12)  # window (-1, -1, 12)
    assert crop[0].max() == 0 and crop[:, 0].max() == 0
    assert (crop[1:, 1:] == 200).all()
    corner = crop_object(image, (15, 15, 10, 10), size=12)  # window (14, 14, 12): 6 px inside
    assert (corner[:6, :6] == 200).all() and corner[6:].max() == 0 and corner[:, 6:].max() == 0


def test_box_entirely_outside_gives_a_black_crop() -> None:
    image = np.full((20, 20, 3), 255, dtype=np.uint8)
    assert crop_object(image, (100, 100, 5, 5), size=8).max() == 0


def test_tiny_box_is_upsampled_to_the_crop_size() -> None:
    image = np.zeros((30, 30, 3), dtype=np.uint8)
    image[10, 10] = 255
    crop = crop_object(image, (10, 10, 0.5, 0.5), size=16)
    assert crop.shape == (16, 16, 3) and (crop == 255).all()


def test_crop_objects_shapes_and_normalisation() -> None:
    image = np.full((32, 32, 3), 255, dtype=np.uint8)
    crops = crop_objects(image, np.array([[0, 0, 8, 8], [4, 4, 20, 10]]), size=10)
    assert crops.shape == (2, 3, 10, 10) and crops.dtype == torch.uint8
    assert crop_objects(image, np.zeros((0, 4)), size=10).shape == (0, 3, 10, 10)
    white = normalise(torch.full((1, 3, 2, 2), 255, dtype=torch.uint8), (0.5, 0.5, 0.5), (0.25, 0.5, 1.0))
    assert white[0, :, 0, 0].tolist() == pytest.approx([2.0, 1.0, 0.5])
