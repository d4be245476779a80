"""Importing a campaign: images, objects with display masks and (task, image) items, all or nothing."""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath, PureWindowsPath

import orjson
from PIL import Image, UnidentifiedImageError
from sqlalchemy import Engine, text
from tqdm import tqdm

from cocotasks.annotate.db import is_id, refresh_statistics, write_tx
from cocotasks.annotate.schema import GOLD
from cocotasks.annotate.submissions import add_open_items
from cocotasks.catalogue import Catalogue, load_catalogue
from cocotasks.categories import category_by_id
from cocotasks.io.errors import CocoTasksError, input_error
from cocotasks.io.image_lists import SPLITS, find_image_list_tasks, image_list_path, read_image_list
from cocotasks.io.instances import load_instances
from cocotasks.overlays import MaskError, display_polygons


@dataclass
class ImportPlan:
    """Everything one import will write, checked before the database is touched."""

    images: list[dict] = field(default_factory=list)
    objects: list[dict] = field(default_factory=list)
    items: list[dict] = field(default_factory=list)
    tasks: list[dict] = field(default_factory=list)

    def summary(self) -> dict[str, int]:
        """Counts of what the plan holds."""
        return {
            "tasks": len(self.tasks),
            "images": len(self.images),
            "objects": len(self.objects),
            "items": len(self.items),
        }


def plan_import(
    instances: Iterable[str | Path],
    lists_dir: str | Path,
    images_dir: str | Path,
    tasks: list[int] | None = None,
    catalogue: Catalogue | None = None,
    progress: bool = True,
) -> ImportPlan:
    """Read and check instances, image lists and image files; raise a one-line error on the first problem."""
    catalogue = catalogue or load_catalogue()
    lists_dir, images_dir = Path(lists_dir), Path(images_dir)
    if not images_dir.is_dir():
        raise input_error(images_dir, None, "image directory not found")
    coco_images, anns_by_image = _read_instances(instances)
    plan = ImportPlan()
    needed: dict[int, None] = {}
    for split in SPLITS:
        found = find_image_list_tasks(lists_dir, split)
        for task in found if tasks is None else [t for t in tasks if t in found]:
            list_path = image_list_path(lists_dir, task, split)
            catalogue.select([task])
            for position, image_id in enumerate(read_image_list(list_path)):
                if image_id not in coco_images:
                    raise input_error(list_path, f"line {position + 1}", f"image {image_id} is in no instances file")
                plan.items.append({"task": task, "image_id": image_id, "split": split, "position": position})
                needed[image_id] = None
    if not plan.items:
        wanted = "" if tasks is None else f" for tasks {tasks}"
        raise input_error(lists_dir, None, f"no image lists imgIds_task_{{t}}_{{train|test}}.txt{wanted}")
    seen_items: dict[tuple[int, int], str] = {}
    for item in plan.items:
        key = (item["task"], item["image_id"])
        if key in seen_items:
            raise input_error(
                lists_dir,
                f"task {key[0]}",
                f"image {key[1]} is in both the {seen_items[key]} and the {item['split']} list",
            )
        seen_items[key] = item["split"]
    plan.tasks = [
        {"number": t.number, "name": t.name, "prompt": t.prompt}
        for t in catalogue.select(sorted({i["task"] for i in plan.items}))
    ]
    for image_id in tqdm(needed, desc="checking images", unit="img", disable=None if progress else True):
        source, image = coco_images[image_id]
        plan.images.append(image_row(image, images_dir, source))
        for index, ann in anns_by_image.get(image_id, []):
            plan.objects.append(object_row(ann, image, source, index))
    return plan


def _read_instances(
    paths: Iterable[str | Path],
) -> tuple[dict[int, tuple[Path, dict]], dict[int, list[tuple[int, dict]]]]:
    coco_images: dict[int, tuple[Path, dict]] = {}
    anns_by_image: dict[int, list[tuple[int, dict]]] = {}
    ann_source: dict[int, Path] = {}
    paths = [Path(p) for p in paths]
    if not paths:
        raise CocoTasksError("no instances file given (--instances FILE)")
    for path in paths:
        data = load_instances(path)
        for i, image in enumerate(data["images"]):
            _check_image(image, path, i)
            if image["id"] in coco_images and coco_images[image["id"]][1] != image:
                raise input_error(
                    path,
                    f"images[{i}].id",
                    f"image {image['id']} differs from the one in {coco_images[image['id']][0]}",
                )
            coco_images[image["id"]] = (path, image)
        for i, ann in enumerate(data["annotations"]):
            _check_annotation(ann, path, i)
            if ann["id"] in ann_source:
                raise input_error(
                    path, f"annotations[{i}].id", f"annotation {ann['id']} is also in {ann_source[ann['id']]}"
                )
            ann_source[ann["id"]] = path
            anns_by_image.setdefault(ann["image_id"], []).append((i, ann))
    return coco_images, anns_by_image


def _check_image(image: dict, path: Path, index: int) -> None:
    """The fields of ``images[index]`` the campaign stores: integer id and size, a file name inside the folder."""
    where = f"images[{index}]"
    if not is_id(image["id"]):
        raise input_error(path, f"{where}.id", f"expected a non-negative integer, got {image['id']!r}")
    for key in ("width", "height"):
        if not (is_id(image[key]) and image[key] > 0):
            raise input_error(path, f"{where}.{key}", f"expected a positive integer, got {image[key]!r}")
    name = image["file_name"]
    if not isinstance(name, str) or not name.strip():
        raise input_error(path, f"{where}.file_name", f"expected a file name, got {name!r}")
    if PurePosixPath(name).is_absolute() or PureWindowsPath(name).is_absolute() or ".." in re.split(r"[/\\]", name):
        raise input_error(path, f"{where}.file_name", f"{name!r} lies outside the image folder")


def _check_annotation(ann: dict, path: Path, index: int) -> None:
    """The fields of ``annotations[index]`` the campaign stores: integer ids, a COCO class, crowd 0/1, a box."""
    where = f"annotations[{index}]"
    if not is_id(ann["id"]):
        raise input_error(path, f"{where}.id", f"expected a non-negative integer, got {ann['id']!r}")
    category = ann["category_id"]
    if not is_id(category) or category not in category_by_id():
        raise input_error(path, f"{where}.category_id", f"{category!r} is not a COCO category id")
    if type(ann["iscrowd"]) is not int or ann["iscrowd"] not in (0, 1):
        raise input_error(path, f"{where}.iscrowd", f"must be 0 or 1, got {ann['iscrowd']!r}")
    box = ann["bbox"]
    if not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v >= 0 for v in box):
        raise input_error(path, f"{where}.bbox", f"expected 4 non-negative numbers [x, y, width, height], got {box!r}")


def image_row(image: dict, images_dir: Path, source: Path) -> dict:
    name = image["file_name"]
    path = images_dir / name
    if not path.is_file():
        path = images_dir / Path(name).name
    if not path.is_file():
        raise input_error(images_dir / name, None, f"image file not found (image {image['id']} of {source})")
    try:
        with Image.open(path) as opened:
            width, height = opened.size
    except (UnidentifiedImageError, OSError) as exc:
        raise input_error(path, None, f"not a readable image ({exc})") from None
    if (width, height) != (image["width"], image["height"]):
        raise input_error(path, None, f"image is {width}×{height} but {source} says {image['width']}×{image['height']}")
    return {
        "id": image["id"],
        "path": str(path.resolve()),
        "width": width,
        "height": height,
        "coco": orjson.dumps(image).decode(),
    }


def object_row(ann: dict, image: dict, source: Path, index: int) -> dict:
    where = f"annotations[{index}].segmentation"
    if "segmentation" not in ann:
        raise input_error(source, where, "missing field")
    try:
        polygons = display_polygons(ann["segmentation"], image["height"], image["width"])
    except MaskError as exc:
        raise input_error(source, where, f"broken mask of annotation {ann['id']}: {exc}") from None
    return {
        "id": ann["id"],
        "image_id": ann["image_id"],
        "category_id": ann["category_id"],
        "iscrowd": ann["iscrowd"],
        "polygons": orjson.dumps(polygons).decode(),
        "coco": orjson.dumps(ann).decode(),
    }


def import_campaign(
    engine: Engine,
    instances: Iterable[str | Path],
    lists_dir: str | Path,
    images_dir: str | Path,
    tasks: list[int] | None = None,
    catalogue: Catalogue | None = None,
    progress: bool = True,
) -> dict[str, int]:
    """Import images, objects and items from instances files, image lists and an image folder; all or nothing."""
    plan = plan_import(instances, lists_dir, images_dir, tasks=tasks, catalogue=catalogue, progress=progress)
    return apply_import(engine, plan)


def apply_import(engine: Engine, plan: ImportPlan) -> dict[str, int]:
    """Write a checked plan in one transaction; what is already there (same ids) is kept.

    Returns the counts of rows added. An item whose task and image exist with another split is an error
    and nothing is written.
    """
    added = {"tasks": 0, "images": 0, "objects": 0, "items": 0}
    with write_tx(engine) as conn:
        have_tasks = set(conn.execute(text("SELECT number FROM tasks")).scalars())
        have_images = set(conn.execute(text("SELECT id FROM images")).scalars())
        have_objects = set(conn.execute(text("SELECT id FROM objects")).scalars())
        have_items = {(t, i): s for t, i, s in conn.execute(text("SELECT task, image_id, split FROM items"))}
        rows = {
            "tasks": [t for t in plan.tasks if t["number"] not in have_tasks],
            "images": [i for i in plan.images if i["id"] not in have_images],
            "objects": [o for o in plan.objects if o["id"] not in have_objects],
        }
        new_items = []
        for item in plan.items:
            split = have_items.get((item["task"], item["image_id"]))
            if split is None:
                new_items.append(item)
            elif split != item["split"]:
                raise CocoTasksError(
                    f"task {item['task']} image {item['image_id']}: already imported in the {split} split, "
                    f"now listed in {item['split']}"
                )
        statements = {
            "tasks": "INSERT INTO tasks (number, name, prompt) VALUES (:number, :name, :prompt)",
            "images": "INSERT INTO images (id, path, width, height, coco) VALUES (:id, :path, :width, :height, :coco)",
            "objects": "INSERT INTO objects (id, image_id, category_id, iscrowd, polygons, coco) "
            "VALUES (:id, :image_id, :category_id, :iscrowd, :polygons, :coco)",
        }
        for table, statement in statements.items():
            if rows[table]:
                conn.execute(text(statement), rows[table])
            added[table] = len(rows[table])
        if new_items:
            conn.execute(
                text(
                    "INSERT INTO items (task, image_id, split, position, done_count) "
                    "VALUES (:task, :image_id, :split, :position, 0)"
                ),
                new_items,
            )
        added["items"] = len(new_items)
        add_open_items(conn, sum(item["split"] != GOLD for item in new_items))  # no votes yet: all open
    refresh_statistics(engine, ["tasks", "images", "objects", "items", "leases", "submissions"])
    return added
