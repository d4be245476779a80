"""Rendering: attributes show in the pixels, occlusion, polygons traced from the visible part."""

from __future__ import annotations

import numpy as np
from pycocotools import mask as mask_utils

from cocotasks.demo.scenes import MIN_VISIBLE_FRACTION, render_scene, sample_scene


def _render(seed: int, names: list[str]):
    rng = np.random.default_rng(seed)
    return render_scene(rng, sample_scene(rng, names))


def _mask(obj, h: int, w: int) -> np.ndarray:
    rle = mask_utils.frPyObjects(obj.segmentation, h, w)
    return mask_utils.decode(mask_utils.merge(rle) if isinstance(rle, list) else rle).astype(bool)


def test_material_size_and_damage_are_visible() -> None:
    colours: dict[str, list[np.ndarray]] = {"glass": [], "plastic": []}
    sizes, heights, dark = [], [], {"intact": [], "damaged": []}
    for seed in range(60):
        scene = _render(seed, ["bottle"])
        (obj,) = [o for o in scene.objects if not o.iscrowd]
        h, w = scene.image.shape[:2]
        inside = scene.image[_mask(obj, h, w)]
        colours[obj.instance.material].append(inside.mean(axis=0))
        sizes.append(obj.instance.size)
        heights.append(obj.bbox[3] / min(h, w))
        dark[obj.instance.state].append(float((inside.max(axis=1) < 40).mean()))
    glass, plastic = (np.mean(colours[m], axis=0) for m in ("glass", "plastic"))
    assert np.abs(glass - plastic).max() > 40
    assert np.corrcoef(sizes, heights)[0, 1] > 0.6
    assert dark["damaged"] and min(dark["damaged"]) > max(dark["intact"])


def test_occlusion_keeps_enough_and_traces_the_visible_part() -> None:
    fractions = []
    for seed in range(40):
        scene = _render(seed, ["dining table", "chair", "chair", "cup", "bottle", "knife", "person"])
        assert scene.objects
        h, w = scene.image.shape[:2]
        union = np.zeros((h, w), dtype=int)
        for obj in scene.objects:
            union += _mask(obj, h, w)
            fractions.append(obj.visible_fraction)
        assert union.max() <= 2  # visible parts barely touch (polygon rounding only)
    assert min(fractions) >= MIN_VISIBLE_FRACTION
    assert sum(f < 0.95 for f in fractions) > 10


def test_sample_scene_is_deterministic_and_within_bounds() -> None:
    a, b = _render(5, ["couch", "tv", "cat"]), _render(5, ["couch", "tv", "cat"])
    assert np.array_equal(a.image, b.image)
    h, w = a.image.shape[:2]
    assert 160 <= h <= 242 and 176 <= w <= 258
    for obj in a.objects:
        x, y, bw, bh = obj.bbox
        assert x >= 0 and y >= 0 and x + bw <= w and y + bh <= h
