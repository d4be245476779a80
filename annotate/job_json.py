"""The job as the annotation page's script reads it: task, image, objects with outlines, own choice, progress."""

from __future__ import annotations

import time

import orjson
from flask import url_for
from sqlalchemy import Connection

from cocotasks.annotate.db import first, read_tx, write_tx
from cocotasks.annotate.queue import PROGRESS_COLUMNS, Item, peek, progress
from cocotasks.annotate.store import Store


def job_json(store: Store, user_id: int, item: Item) -> dict:
    """``{"task", "image", "objects", "submitted", "progress"}`` of ``item``, with this annotator's own vote only."""
    with read_tx(store.engine) as conn:
        return _job(conn, store, user_id, item)


def next_job_json(store: Store, user_id: int, now: float | None = None) -> dict:
    """Lease the next job and read it, in one transaction: ``{"job": {...}}``, or ``{"job": None, "progress"}``.

    The job also has ``next_image``: the URL of the picture of the job most likely to follow (for the page
    to preload), or None.
    """
    now = time.time() if now is None else now
    k = store.annotators_per_item
    with write_tx(store.engine) as conn:
        lease = store.lease_next(conn, user_id, now)
        if lease.item is None:
            return {"job": None, "progress": progress(conn, user_id, k)}
        job = _job(conn, store, user_id, lease.item)
        if lease.after is None:
            upcoming = peek(conn, user_id, k, lease.item.id)
        else:
            upcoming = lease.after[0] if lease.after else None
        job["next_image"] = None if upcoming is None else url_for("views.image", image_id=upcoming.image_id)
        return {"job": job}


def _job(conn: Connection, store: Store, user_id: int, item: Item) -> dict:
    count, selected, none_suitable, done, remaining = first(
        conn,
        "SELECT (SELECT COUNT(*) FROM objects WHERE image_id = :i), "
        "(SELECT selected FROM submissions WHERE user_id = :u AND item_id = :item), "
        "(SELECT none_suitable FROM submissions WHERE user_id = :u AND item_id = :item), "
        f"{PROGRESS_COLUMNS}",
        {"i": item.image_id, "u": user_id, "item": item.id, "k": store.annotators_per_item},
    )
    task, image = store.imported.headers(conn, item.task, item.image_id)
    return {
        "task": task,
        "image": image,
        "objects": store.imported.objects(conn, item.image_id, count),
        "submitted": None if selected is None else {"selected": orjson.loads(selected), "none": bool(none_suitable)},
        "progress": {"done": done, "remaining": remaining},
    }
