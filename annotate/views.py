"""The annotator's pages and JSON API: next job, one job, submit, own finished jobs, images; and the job as the
page's script reads it (task, image, objects with outlines, own choice, progress)."""

from __future__ import annotations

import time

import orjson
from flask import Blueprint, abort, current_app, jsonify, render_template, request, send_file, session, url_for
from sqlalchemy import Connection

from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.db import begin_write, first, is_id, read_tx
from cocotasks.annotate.queue import (
    PROGRESS_COLUMNS,
    Item,
    image_path,
    item_of,
    lease_next,
    may_see_image,
    peek,
    progress,
    progress_of,
)
from cocotasks.annotate.request import DATABASE_ERRORS, current_user, get_db, request_conn, writes
from cocotasks.annotate.submissions import SubmitError, my_submissions, submit_in

bp = Blueprint("views", __name__)


@bp.get("/")
def annotate():
    """The annotation page; its script asks for the next job (and opens the policy on a session's first)."""
    first = not session.get("policy_shown")
    session["policy_shown"] = True
    return render_template("annotate.html", review=None, show_policy=first)


@bp.get("/review/<int:task>/<int:image_id>")
def review(task: int, image_id: int):
    """The annotation page opened on one of the annotator's own finished (or leased) jobs, to edit it."""
    if item_of(get_db().engine, current_user(), task, image_id) is None:
        abort(404)
    return render_template("annotate.html", review={"task": task, "image": image_id})


@bp.get("/jobs")
def jobs():
    """The annotator's finished jobs, newest first."""
    user, campaign = current_user(), get_db()
    return render_template("jobs.html", jobs=my_submissions(campaign.engine, user.id),
                           progress=progress_of(campaign.engine, user.id, campaign.annotators_per_item))


@bp.get("/image/<int:image_id>")
def image(image_id: int):
    """An image file, for users who have a job on it (admins: any)."""
    campaign = get_db()
    path = image_path(campaign.engine, image_id)
    if path is None or not may_see_image(campaign.engine, current_user(), image_id, campaign.annotators_per_item):
        abort(404)
    if not path.is_file():
        abort(410)
    response = send_file(path, max_age=3600, conditional=True)
    response.cache_control.public = False  # behind a login: browsers may keep it, shared caches not
    response.cache_control.private = True
    return response


@bp.post("/api/next")
@writes
def api_next():
    """Lease the next job: ``{"job": {...}}`` or ``{"job": null, "progress": ...}`` when nothing is left.

    The job's ``next_image`` is the picture of the job most likely to follow (for the page to preload), or null.
    """
    conn = request_conn()
    job = next_job_json(conn, get_db(), current_user().id)
    conn.commit()
    return jsonify(job)


@bp.get("/api/job/<int:task>/<int:image_id>")
def api_job(task: int, image_id: int):
    """One job of this annotator (leased or done), with their own earlier choice if any."""
    user, campaign = current_user(), get_db()
    item = item_of(campaign.engine, user, task, image_id)
    if item is None:
        return jsonify(error="no such job of yours"), 404
    return jsonify(job=job_json(campaign, user.id, item))


@bp.post("/api/submit")
@writes
def api_submit():
    """Record the annotator's choice: ``{"task", "image_id", "selected": [ann ids], "none": bool}``; answers
    ``{"result"}``. With ``"next": true`` the answer also holds the annotator's next job as ``/api/next`` gives it
    (``"job"``, or ``"job": null`` and ``"progress"``), leased in a transaction of its own once the vote is
    committed (one request a job; no item lock is held while a lease is sought). When only that lease fails (the
    database unavailable), the answer is the stored vote's ``{"result"}`` alone: the page then asks ``/api/next``."""
    body = request.get_json(silent=True)
    if not isinstance(body, dict):
        return jsonify(error="expected a JSON object"), 400
    task, image_id = body.get("task"), body.get("image_id")
    if not (is_id(task) and is_id(image_id)):
        return jsonify(error="task and image_id must be integers"), 400
    conn, campaign, user_id = request_conn(), get_db(), current_user().id
    try:
        result = submit_in(conn, campaign, user_id, task, image_id, body.get("selected"), body.get("none", False))
    except SubmitError as exc:
        return jsonify(error=exc.message), exc.status
    if body.get("next") is not True:
        return jsonify(result=result)
    try:
        begin_write(conn)
        following = next_job_json(conn, campaign, user_id)
        conn.commit()
    except DATABASE_ERRORS as exc:
        current_app.logger.error("next job after a stored vote: database unavailable: %s", exc)
        return jsonify(result=result)
    return jsonify(result=result, **following)


def job_json(campaign: Campaign, user_id: int, item: Item) -> dict:
    """``{"task", "image", "objects", "submitted", "progress"}`` of ``item``, with this annotator's own vote only."""
    with read_tx(campaign.engine) as conn:
        return _read_job(conn, campaign, user_id, item)


def next_job_json(conn: Connection, campaign: Campaign, user_id: int, now: float | None = None) -> dict:
    """Lease the next job and read it, in ``conn``'s write transaction (the caller commits): ``{"job": {...}}``,
    or ``{"job": None, "progress"}``.

    The job also has ``next_image``: the URL of the picture of the job most likely to follow (for the page
    to preload), or None.
    """
    now = time.time() if now is None else now
    k = campaign.annotators_per_item
    lease = lease_next(conn, user_id, now, k, campaign.lease_seconds)
    if lease.item is None:
        return {"job": None, "progress": progress(conn, user_id, k)}
    if lease.progress is None:  # a renewed or gold lease: read like any job
        job = _read_job(conn, campaign, user_id, lease.item)
    else:  # a new lease from the candidates, which told its image's objects and the progress (no vote yet)
        job = _job(conn, campaign, lease.item, lease.objects, None, lease.progress)
    upcoming = lease.after[0] if lease.after else None
    if lease.after is None:
        upcoming = peek(conn, user_id, k, lease.item.id)
    job["next_image"] = None if upcoming is None else url_for("views.image", image_id=upcoming.image_id)
    return {"job": job}


def _read_job(conn: Connection, campaign: Campaign, user_id: int, item: Item) -> dict:
    count, selected, none_suitable, done, remaining = first(
        conn,
        "SELECT (SELECT COUNT(*) FROM objects WHERE image_id = :i), "
        "(SELECT selected FROM submissions WHERE user_id = :u AND item_id = :item), "
        "(SELECT none_suitable FROM submissions WHERE user_id = :u AND item_id = :item), "
        f"{PROGRESS_COLUMNS}",
        {"i": item.image_id, "u": user_id, "item": item.id, "k": campaign.annotators_per_item},
        columns=5,
    )
    submitted = None if selected is None else {"selected": orjson.loads(selected), "none": bool(none_suitable)}
    return _job(conn, campaign, item, count, submitted, {"done": done, "remaining": remaining})


def _job(conn: Connection, campaign: Campaign, item: Item, objects: int, submitted: dict | None,
         progress: dict) -> dict:
    task, image = campaign.imported.headers(conn, item.task, item.image_id)
    return {
        "task": task,
        "image": image,
        "objects": campaign.imported.objects(conn, item.image_id, objects),
        "submitted": submitted,
        "progress": progress,
    }
