"""What an import writes once and never alters, kept in memory by each server process after its first read.

Task texts, image sizes and item ids never change once imported; an image's objects are never altered
or deleted, but a later import may add some, so a cached list is used only while the image's object
count (read with the job, in the same statement) still matches, and a chosen id missing from a cached
selectable set is looked up again before it is refused.
"""

from __future__ import annotations

import orjson
from sqlalchemy import Connection

from cocotasks.annotate.db import first, rows
from cocotasks.categories import category_by_id

MAX_ENTRIES = 16384  # per cache; a full cache starts afresh (a campaign's hot set is far smaller)


def _remember(cache: dict, key: object, value: object) -> None:
    if len(cache) >= MAX_ENTRIES:
        cache.clear()
    cache[key] = value


class ImportedRows:
    """Per-process caches of imported rows (thread-safe: each read or write of a dict is atomic)."""

    def __init__(self) -> None:
        """Empty caches."""
        self._headers: dict[tuple[int, int], tuple[dict, dict]] = {}
        self._objects: dict[int, list[dict]] = {}
        self._items: dict[tuple[int, int], int] = {}
        self._selectable: dict[int, frozenset[int]] = {}

    def headers(self, conn: Connection, task: int, image_id: int) -> tuple[dict, dict]:
        """``({"number", "name", "prompt"}, {"id", "width", "height"})`` of a job's task and image."""
        cached = self._headers.get((task, image_id))
        if cached is None:
            name, prompt, width, height = first(
                conn,
                "SELECT t.name, t.prompt, im.width, im.height FROM tasks t, images im "
                "WHERE t.number = :t AND im.id = :i",
                {"t": task, "i": image_id},
            )
            task_json = {"number": task, "name": name, "prompt": prompt}
            cached = task_json, {"id": image_id, "width": width, "height": height}
            _remember(self._headers, (task, image_id), cached)
        return cached

    def objects(self, conn: Connection, image_id: int, count: int) -> list[dict]:
        """The image's objects as the page draws them (id order), given how many the database holds now.

        The returned list is shared: callers must not change it.
        """
        cached = self._objects.get(image_id)
        if cached is None or len(cached) != count:
            names = category_by_id()
            cached = [
                {
                    "id": ann_id,
                    "category": names.get(category, {"name": f"class {category}"})["name"],
                    "supercategory": names.get(category, {}).get("supercategory"),
                    "crowd": bool(crowd),
                    "polygons": orjson.loads(polygons),
                }
                for ann_id, category, crowd, polygons in rows(
                    conn,
                    "SELECT id, category_id, iscrowd, polygons FROM objects WHERE image_id = :i ORDER BY id",
                    {"i": image_id},
                )
            ]
            _remember(self._objects, image_id, cached)
        return cached

    def known_item(self, task: int, image_id: int, chosen: list[int]) -> tuple[int, frozenset[int]] | None:
        """The item id of (task, image) and its image's selectable ids, when both are known here and every chosen id
        is selectable; None: look it up."""
        item_id = self._items.get((task, image_id))
        selectable = self._selectable.get(image_id)
        if item_id is None or selectable is None or not selectable.issuperset(chosen):
            return None
        return item_id, selectable

    def remember_item(self, task: int, image_id: int, item_id: int, selectable: frozenset[int]) -> None:
        """Keep what a lookup found: the item id of (task, image) and the image's selectable object ids."""
        _remember(self._items, (task, image_id), item_id)
        _remember(self._selectable, image_id, selectable)
