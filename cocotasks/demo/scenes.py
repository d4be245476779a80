"""Scenes of the demo world: which objects stand where (sampling) and how they look (rendering).

Rendering draws every object back to front with OpenCV, so nearer objects occlude farther ones; each
object's COCO polygon is traced from its visible pixels, so masks, boxes and areas agree.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from pycocotools import mask as mask_utils

from cocotasks.demo.classes import (
    CROWD_CLASSES,
    MATERIALS,
    THEME_COLOURS,
    THEME_WEIGHTS,
    THEMES,
    ObjectClass,
    demo_classes,
)
from cocotasks.demo.preferences import Instance

MIN_VISIBLE_FRACTION = 0.4
MIN_VISIBLE_PIXELS = 40
DAMAGE_RATE = 0.25
REPEAT_SCENE_RATE = 0.25
CROWD_RATE = 0.08
OBJECTS_SHARE = 0.38  # objects per scene: 1 + Binomial(11, OBJECTS_SHARE)


@dataclass
class Placed:
    """An object of a scene: its attributes and its silhouette in image pixels."""

    instance: Instance
    points: np.ndarray  # (k, 2) int32 polygon in pixels
    depth: float  # larger is nearer (drawn later)
    colour: tuple[int, int, int]

    @property
    def object_class(self) -> ObjectClass:
        """The demo class of this object."""
        return demo_classes()[self.instance.category]


@dataclass
class Crowd:
    """A crowd region: many small shapes of one class, annotated as one RLE mask with iscrowd=1."""

    category: str
    shapes: list[np.ndarray]
    colour: tuple[int, int, int]


@dataclass
class Scene:
    """One image's layout before drawing."""

    width: int
    height: int
    theme: str
    horizon: int
    objects: list[Placed]
    crowd: Crowd | None = None


@dataclass
class DrawnObject:
    """One annotation of a rendered image (COCO fields, without ids) and the attributes behind it."""

    category_id: int
    segmentation: list[list[float]] | dict
    area: float
    bbox: list[float]
    iscrowd: int
    instance: Instance | None = None
    visible_fraction: float = 1.0


@dataclass
class RenderedScene:
    """A drawn image (BGR) and its annotations, back to front."""

    image: np.ndarray
    objects: list[DrawnObject] = field(default_factory=list)


def _choice(rng: np.random.Generator, weights: dict[str, float]) -> str:
    names = list(weights)
    p = np.array([weights[n] for n in names], dtype=float)
    return names[int(rng.choice(len(names), p=p / p.sum()))]


def sample_instance(rng: np.random.Generator, name: str) -> Instance:
    """Draw the hidden attributes of one object of class ``name``."""
    cls = demo_classes()[name]
    materials = [m for m, _ in cls.materials]
    p = np.array([w for _, w in cls.materials])
    material = materials[int(rng.choice(len(materials), p=p / p.sum()))]
    damaged = cls.kind == "tool" and rng.random() < DAMAGE_RATE
    size = round(float(rng.uniform(0.7, 1.3)), 3)
    return Instance(name, size, material, "damaged" if damaged else "intact")


# Dyed materials take a class-specific channel order, so that e.g. plastic cups and plastic skis differ.
_DYED = ("plastic", "fabric", "foam")


def _class_colour(rng: np.random.Generator, obj: Instance) -> tuple[int, int, int]:
    base = np.array(MATERIALS[obj.material][0], dtype=float)
    if obj.material in _DYED:
        base = np.roll(base, sum(map(ord, obj.category)) % 3)
    jitter = rng.normal(0, 8, 3)
    return tuple(int(v) for v in np.clip(base + jitter, 0, 255))


def _scene_classes(rng: np.random.Generator, theme: str) -> list[str]:
    weights = THEMES[theme]
    if rng.random() < REPEAT_SCENE_RATE:
        tools = {n: w for n, w in weights.items() if demo_classes()[n].kind == "tool"}
        repeated = _choice(rng, tools)
        names = [repeated] * int(rng.integers(2, 6))
        names += [_choice(rng, weights) for _ in range(int(rng.integers(0, 4)))]
    else:
        count = 1 + int(rng.binomial(11, OBJECTS_SHARE))
        names = [_choice(rng, weights) for _ in range(count)]
    return names[:12]


def sample_scene(rng: np.random.Generator, names: list[str] | None = None) -> Scene:
    """Sample an image layout: size, theme, objects (``names`` fixes the classes) and maybe a crowd."""
    width = int(rng.integers(88, 129)) * 2
    height = int(rng.integers(80, 121)) * 2
    theme = _choice(rng, THEME_WEIGHTS)
    horizon = int(height * rng.uniform(0.35, 0.6))
    scale = min(width, height) / 224 * rng.uniform(0.85, 1.15)
    names = names if names is not None else _scene_classes(rng, theme)
    # tables first, so that small things can stand on them
    names = sorted(names, key=lambda n: n != "dining table")
    objects: list[Placed] = []
    tables: list[Placed] = []
    for name in names:
        inst = sample_instance(rng, name)
        cls = demo_classes()[name]
        w, h = cls.box[0] * inst.size * scale, cls.box[1] * inst.size * scale
        fit = min(1.0, 0.95 * width / w, 0.95 * height / h)  # the largest things must fit the image
        w, h = max(6.0, w * fit), max(6.0, h * fit)
        x0 = rng.uniform(0, width - w)
        if cls.placement == "top" and tables and rng.random() < 0.7:
            table = tables[int(rng.integers(len(tables)))]
            tx0, ty0 = table.points.min(axis=0)
            tx1 = table.points.max(axis=0)[0]
            x0 = float(np.clip(rng.uniform(tx0, max(tx0, tx1 - w)), 0, width - w))
            bottom = ty0 + rng.uniform(1, 4)
            depth = table.depth + 0.01 + rng.uniform(0, 0.5)
        elif cls.placement == "top":
            bottom = rng.uniform(max(h, horizon * 0.8), height)
            depth = bottom
        else:
            bottom = rng.uniform(max(h, horizon + 0.2 * (height - horizon)), height)
            depth = bottom
        unit = np.array(cls.polygon, dtype=float)
        if rng.random() < 0.5:
            unit[:, 0] = 1.0 - unit[:, 0]
        pts = np.stack([x0 + unit[:, 0] * w, bottom - h + unit[:, 1] * h], axis=1)
        pts = np.clip(np.round(pts), [0, 0], [width - 1, height - 1]).astype(np.int32)
        placed = Placed(inst, pts, float(depth), _class_colour(rng, inst))
        objects.append(placed)
        if name == "dining table":
            tables.append(placed)
    crowd = _sample_crowd(rng, theme, width, height, horizon) if rng.random() < CROWD_RATE else None
    return Scene(width, height, theme, horizon, objects, crowd)


def _sample_crowd(rng: np.random.Generator, theme: str, width: int, height: int, horizon: int) -> Crowd:
    category = {"living": "book", "office": "book", "bedroom": "book", "dining": "banana"}.get(theme, "person")
    if category not in CROWD_CLASSES:
        category = "person"
    cls = demo_classes()[category]
    unit_w, unit_h = (cls.box[0] * 0.35, cls.box[1] * 0.35)
    x0 = rng.uniform(0, width * 0.6)
    y0 = rng.uniform(0, max(1.0, horizon - unit_h))
    shapes = []
    for _ in range(int(rng.integers(6, 14))):
        x = x0 + rng.uniform(0, width * 0.35)
        y = y0 + rng.uniform(0, unit_h)
        unit = np.array(cls.polygon, dtype=float)
        pts = np.stack([x + unit[:, 0] * unit_w, y + unit[:, 1] * unit_h], axis=1)
        shapes.append(np.clip(np.round(pts), [0, 0], [width - 1, height - 1]).astype(np.int32))
    inst = sample_instance(rng, category)
    return Crowd(category, shapes, _class_colour(rng, inst))


def _background(rng: np.random.Generator, scene: Scene) -> np.ndarray:
    wall, floor = THEME_COLOURS[scene.theme]
    img = np.empty((scene.height, scene.width, 3), dtype=np.float32)
    rows = np.arange(scene.height, dtype=np.float32)[:, None]
    shade = 0.85 + 0.25 * rows / scene.height
    img[: scene.horizon] = np.array(wall, dtype=np.float32) * shade[: scene.horizon, :, None]
    img[scene.horizon :] = np.array(floor, dtype=np.float32) * shade[scene.horizon :, :, None]
    img += rng.normal(0, 5, img.shape).astype(np.float32)
    return img


def _paint(rng: np.random.Generator, img: np.ndarray, mask: np.ndarray, colour: tuple[int, int, int],
           texture: str) -> None:
    ys, xs = np.nonzero(mask)
    if ys.size == 0:
        return
    y0, y1, x0, x1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
    region = img[y0:y1, x0:x1]
    m = mask[y0:y1, x0:x1].astype(bool)
    h, w = m.shape
    layer = np.broadcast_to(np.array(colour, dtype=np.float32), (h, w, 3)).copy()
    if texture == "stripes":
        layer[(np.arange(h) // 3) % 2 == 1] *= 0.78
    elif texture == "sheen":
        across = np.abs(np.linspace(-1, 1, w, dtype=np.float32))
        layer *= (1.25 - 0.5 * across)[None, :, None]
    elif texture == "noise":
        layer += rng.normal(0, 14, layer.shape).astype(np.float32)
    else:
        layer += rng.normal(0, 4, layer.shape).astype(np.float32)
    if texture == "glass":
        region[m] = 0.45 * region[m] + 0.55 * layer[m]
    else:
        region[m] = layer[m]


def _outline(img: np.ndarray, points: np.ndarray, colour: tuple[int, int, int], texture: str) -> None:
    if texture == "glass":  # glass shows a bright rim, everything else a dark edge
        edge = tuple(min(255, int(c * 1.3) + 30) for c in colour)
    else:
        edge = tuple(int(c * 0.45) for c in colour)
    cv2.polylines(img, [points], True, edge, 1, lineType=cv2.LINE_8)


def _crack(rng: np.random.Generator, img: np.ndarray, mask: np.ndarray, points: np.ndarray) -> None:
    x0, y0 = points.min(axis=0)
    x1, y1 = points.max(axis=0)
    steps = 6
    xs = np.linspace(x0, x1, steps)
    ys = np.linspace(y0, y1, steps) + rng.uniform(-0.15, 0.15, steps) * max(1, y1 - y0)
    if rng.random() < 0.5:
        ys = ys[::-1]
    line = np.stack([xs, ys], axis=1).round().astype(np.int32)
    layer = img.copy()
    cv2.polylines(layer, [line], False, (15, 15, 15), 2, lineType=cv2.LINE_8)
    img[mask] = layer[mask]


def _fill(points: np.ndarray, height: int, width: int) -> np.ndarray:
    canvas = np.zeros((height, width), dtype=np.uint8)
    cv2.fillPoly(canvas, [points], 1)
    return canvas.astype(bool)


def _polygons(visible: np.ndarray) -> list[list[float]]:
    contours, _ = cv2.findContours(visible.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    polys = []
    for c in contours:
        if len(c) >= 3 and cv2.contourArea(c) >= 2.0:
            polys.append([float(v) for v in (c.reshape(-1, 2) + 0.5).ravel()])
    return polys


def _uncompressed_rle(mask: np.ndarray) -> dict:
    flat = np.asfortranarray(mask).ravel(order="F").astype(np.uint8)
    change = np.flatnonzero(np.diff(flat)) + 1
    bounds = np.concatenate([[0], change, [flat.size]])
    counts = np.diff(bounds).tolist()
    if flat[0] == 1:
        counts = [0, *counts]
    return {"counts": counts, "size": [int(mask.shape[0]), int(mask.shape[1])]}


PIXEL_CENTRE = 0.5  # traced outlines run through boundary pixels' centres


def _polygon_geometry(polys: list[list[float]], height: int,
                      width: int) -> tuple[list[list[float]], float, list[float]]:
    """Polygons fitted to their mask's box, the mask's area and its tight box (as COCO's boxes are).

    A traced 1-pixel-wide line or sliver rasterises to no pixel, so it would reach past the box of the
    mask; vertices beyond the box (by more than the half pixel of the pixel-centre outline) are pulled
    onto it, which changes no pixel inside it, until the box holds.
    """
    while True:
        rle = mask_utils.merge(mask_utils.frPyObjects(polys, height, width))
        x, y, w, h = (float(v) for v in mask_utils.toBbox(rle))
        m = PIXEL_CENTRE
        fitted = [np.column_stack([np.clip(p[0::2], x - m, x + w + m), np.clip(p[1::2], y - m, y + h + m)])
                  .ravel().tolist() for p in map(np.asarray, polys)]
        if fitted == polys:
            return polys, float(mask_utils.area(rle)), [x, y, w, h]
        polys = fitted


def render_scene(rng: np.random.Generator, scene: Scene) -> RenderedScene:
    """Draw ``scene``; objects hidden too much by nearer ones are dropped (drawn by nothing)."""
    h, w = scene.height, scene.width
    order = sorted(range(len(scene.objects)), key=lambda i: scene.objects[i].depth)
    full = {i: _fill(scene.objects[i].points, h, w) for i in order}
    covered = np.zeros((h, w), dtype=bool)
    kept: dict[int, tuple[np.ndarray, list[list[float]]]] = {}
    for i in reversed(order):  # nearest first: what it leaves visible of the ones behind
        visible = full[i] & ~covered
        total = int(full[i].sum())
        if total == 0 or visible.sum() < max(MIN_VISIBLE_PIXELS, MIN_VISIBLE_FRACTION * total):
            continue
        polys = _polygons(visible)
        if polys:
            kept[i] = (visible, polys)
            covered |= full[i]
    img = _background(rng, scene)
    out: list[DrawnObject] = []
    if scene.crowd is not None:
        crowd_mask = np.zeros((h, w), dtype=bool)
        texture = MATERIALS[demo_classes()[scene.crowd.category].materials[0][0]][1]
        for pts in scene.crowd.shapes:
            shape = _fill(pts, h, w)
            _paint(rng, img, shape, scene.crowd.colour, texture)
            _outline(img, pts, scene.crowd.colour, "flat")
            crowd_mask |= shape
        crowd_visible = crowd_mask & ~covered
        if crowd_visible.sum() >= 100:
            rle = _uncompressed_rle(crowd_visible)
            compressed = mask_utils.frPyObjects(rle, h, w)
            out.append(DrawnObject(demo_classes()[scene.crowd.category].category_id, rle,
                                   float(mask_utils.area(compressed)),
                                   [float(v) for v in mask_utils.toBbox(compressed)], 1))
    for i in order:
        if i not in kept:
            continue
        obj = scene.objects[i]
        texture = MATERIALS[obj.instance.material][1]
        _paint(rng, img, full[i], obj.colour, texture)
        _outline(img, obj.points, obj.colour, texture)
        if obj.instance.state == "damaged":
            _crack(rng, img, full[i], obj.points)
        visible, polys = kept[i]
        polys, area, bbox = _polygon_geometry(polys, h, w)
        out.append(DrawnObject(obj.object_class.category_id, polys, area, bbox, 0, obj.instance,
                               round(float(visible.sum()) / float(full[i].sum()), 3)))
    image = np.clip(img, 0, 255).astype(np.uint8)
    return RenderedScene(image, out)
