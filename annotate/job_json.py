"""The job as the annotation page's script reads it: task, image, objects with outlines, own choice, progress."""

from __future__ import annotations

import orjson
from flask import url_for

from cocotasks.annotate.db import read_tx, sql
from cocotasks.annotate.queue import Item, peek, progress
from cocotasks.annotate.store import Store
from cocotasks.categories import category_by_id


def job_json(store: Store, user_id: int, item: Item, foresee: bool = False) -> dict:
    """``{"task", "image", "objects", "submitted", "progress"}`` of ``item``, with this annotator's own vote only.

    With ``foresee``, also ``next_image``: the URL of the picture of the job most likely to follow (read in
    the same transaction, for the page to preload), or None.
    """
    with read_tx(store.engine) as conn:
        row = conn.execute(
            sql(
                "SELECT t.name, t.prompt, im.width, im.height, s.selected, s.none_suitable FROM tasks t "
                "JOIN images im ON im.id = :i "
                "LEFT JOIN submissions s ON s.user_id = :u AND s.item_id = :item WHERE t.number = :t"
            ),
            {"t": item.task, "i": item.image_id, "u": user_id, "item": item.id},
        ).one()
        names = category_by_id()
        objects = [
            {
                "id": o.id,
                "category": names.get(o.category_id, {"name": f"class {o.category_id}"})["name"],
                "supercategory": names.get(o.category_id, {}).get("supercategory"),
                "crowd": bool(o.iscrowd),
                "polygons": orjson.loads(o.polygons),
            }
            for o in conn.execute(
                sql("SELECT id, category_id, iscrowd, polygons FROM objects WHERE image_id = :i ORDER BY id"),
                {"i": item.image_id},
            )
        ]
        job = {
            "task": {"number": item.task, "name": row.name, "prompt": row.prompt},
            "image": {"id": item.image_id, "width": row.width, "height": row.height},
            "objects": objects,
            "submitted": None
            if row.selected is None
            else {"selected": orjson.loads(row.selected), "none": bool(row.none_suitable)},
            "progress": progress(conn, user_id, store.annotators_per_item),
        }
        if foresee:
            upcoming = peek(conn, user_id, store.annotators_per_item, item.id)
            job["next_image"] = None if upcoming is None else url_for("views.image", image_id=upcoming.image_id)
        return job
