"""The job as the annotation page's script reads it: task, image, objects with outlines, own choice, progress."""

from __future__ import annotations

import time

import orjson
from flask import url_for
from sqlalchemy import Connection

from cocotasks.annotate.db import first, read_tx
from cocotasks.annotate.queue import PROGRESS_COLUMNS, Item, peek, progress
from cocotasks.annotate.store import Store


def job_json(store: Store, user_id: int, item: Item) -> dict:
    """``{"task", "image", "objects", "submitted", "progress"}`` of ``item``, with this annotator's own vote only."""
    with read_tx(store.engine) as conn:
        return _read_job(conn, store, user_id, item)


def next_job_json(store: Store, conn: Connection, user_id: int, now: float | None = None) -> dict:
    """Lease the next job and read it, in ``conn``'s write transaction (the caller commits): ``{"job": {...}}``,
    or ``{"job": None, "progress"}``.

    The job also has ``next_image``: the URL of the picture of the job most likely to follow (for the page
    to preload), or None.
    """
    now = time.time() if now is None else now
    k = store.annotators_per_item
    lease = store.lease_next(conn, user_id, now)
    if lease.item is None:
        return {"job": None, "progress": progress(conn, user_id, k)}
    if lease.progress is None:  # a renewed or gold lease: read like any job
        job = _read_job(conn, store, user_id, lease.item)
    else:  # a new lease from the candidates, which told its image's objects and the progress (no vote yet)
        job = _job(conn, store, lease.item, lease.objects, None, lease.progress)
    upcoming = lease.after[0] if lease.after else None
    if lease.after is None:
        upcoming = peek(conn, user_id, k, lease.item.id)
    job["next_image"] = None if upcoming is None else url_for("views.image", image_id=upcoming.image_id)
    return {"job": job}


def _read_job(conn: Connection, store: Store, user_id: int, item: Item) -> dict:
    count, selected, none_suitable, done, remaining = first(
        conn,
        "SELECT (SELECT COUNT(*) FROM objects WHERE image_id = :i), "
        "(SELECT selected FROM submissions WHERE user_id = :u AND item_id = :item), "
        "(SELECT none_suitable FROM submissions WHERE user_id = :u AND item_id = :item), "
        f"{PROGRESS_COLUMNS}",
        {"i": item.image_id, "u": user_id, "item": item.id, "k": store.annotators_per_item},
    )
    submitted = None if selected is None else {"selected": orjson.loads(selected), "none": bool(none_suitable)}
    return _job(conn, store, item, count, submitted, {"done": done, "remaining": remaining})


def _job(conn: Connection, store: Store, item: Item, objects: int, submitted: dict | None, progress: dict) -> dict:
    task, image = store.imported.headers(conn, item.task, item.image_id)
    return {
        "task": task,
        "image": image,
        "objects": store.imported.objects(conn, item.image_id, objects),
        "submitted": submitted,
        "progress": progress,
    }
