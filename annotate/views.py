"""The annotator's pages and JSON API: next job, one job, submit, own finished jobs, images."""

from __future__ import annotations

from flask import Blueprint, abort, jsonify, render_template, request, send_file, session

from cocotasks.annotate.context import current_user, get_db, request_conn, writes
from cocotasks.annotate.db import is_id
from cocotasks.annotate.job_json import job_json, next_job_json
from cocotasks.annotate.submissions import SubmitError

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
    if get_db().item_of(current_user(), task, image_id) is None:
        abort(404)
    return render_template("annotate.html", review={"task": task, "image": image_id})


@bp.get("/jobs")
def jobs():
    """The annotator's finished jobs, newest first."""
    user = current_user()
    store = get_db()
    return render_template("jobs.html", jobs=store.my_submissions(user.id), progress=store.progress_of(user.id))


@bp.get("/image/<int:image_id>")
def image(image_id: int):
    """An image file, for users who have a job on it (admins: any)."""
    store = get_db()
    path = store.image_path(image_id)
    if path is None or not store.may_see_image(current_user(), image_id):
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
    job = next_job_json(get_db(), conn, current_user().id)
    conn.commit()
    return jsonify(job)


@bp.get("/api/job/<int:task>/<int:image_id>")
def api_job(task: int, image_id: int):
    """One job of this annotator (leased or done), with their own earlier choice if any."""
    user, store = current_user(), get_db()
    item = store.item_of(user, task, image_id)
    if item is None:
        return jsonify(error="no such job of yours"), 404
    return jsonify(job=job_json(store, user.id, item))


@bp.post("/api/submit")
@writes
def api_submit():
    """Record the annotator's choice: ``{"task", "image_id", "selected": [ann ids], "none": bool}``."""
    body = request.get_json(silent=True)
    if not isinstance(body, dict):
        return jsonify(error="expected a JSON object"), 400
    task, image_id = body.get("task"), body.get("image_id")
    if not (is_id(task) and is_id(image_id)):
        return jsonify(error="task and image_id must be integers"), 400
    try:
        result = get_db().submit_in(request_conn(), current_user().id, task, image_id, body.get("selected"),
                                    body.get("none", False))
    except SubmitError as exc:
        return jsonify(error=exc.message), exc.status
    return jsonify(result=result)
