"""What every request passes and works with: its campaign and its one bounded wait for the database, the
logged-in user (the Flask tutorial's ``db`` and ``g.user``), for a view that writes the request's one connection
and transaction, the checks before the view (a live session, then CSRF) and how failures are answered.

The contract the annotation page's script builds on:

- An ``/api/`` request without a valid session (never logged in, logged out, expired, revoked)
  answers **401** ``{"error": "session expired", "login": "/login?next=<page>"}``, where ``<page>``
  is the local path of the page that made the call (its ``Referer``; else ``/review/<task>/<image>``
  for ``/api/job/<task>/<image>``, else ``/``). The session is checked before CSRF, so a lost
  session is never answered with a CSRF 400. ``GET /login?next=<page>`` logs in and goes back to
  ``<page>`` when it is a local path (anything else goes to ``/``).
- When the database cannot be written (read-only, full, unreachable, locked past the request's wait), the
  request answers **503** ``{"error": "database unavailable"}`` with ``Retry-After``; nothing of that request
  was stored, so it can be retried.
- Every other ``/api/`` error is JSON ``{"error": "..."}`` too (400, 403, 404, 405, 409, 413, 429,
  500); HTML routes answer a plain error page that shows no internals.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any
from urllib.parse import urlsplit

import orjson
from flask import (
    Flask,
    Response,
    abort,
    current_app,
    flash,
    g,
    jsonify,
    make_response,
    redirect,
    render_template,
    request,
    session,
    url_for,
)
from flask.json.provider import JSONProvider
from flask_wtf.csrf import CSRFError, CSRFProtect
from sqlalchemy import Connection
from sqlalchemy.exc import InternalError, OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeout
from werkzeug.exceptions import HTTPException, InternalServerError

from cocotasks.annotate.accounts import User
from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.db import begin_write, end_deadline, start_deadline, wait_seconds
from cocotasks.annotate.sessions import session_user

CAMPAIGN_KEY = "cocotasks_campaign"
SESSION_KEY = "sid"  # the cookie's session token (see :mod:`cocotasks.annotate.sessions`)
WRITES = "cocotasks_writes"  # the attribute :func:`writes` sets on a view
PUBLIC_ENDPOINTS = {"auth.login", "static", "web.static"}
SAFE_METHODS = {"GET", "HEAD", "OPTIONS"}
DATABASE_UNAVAILABLE = "database unavailable"
PAGE_MESSAGES = {
    400: "The request could not be understood. Reload the page and try again.",
    403: "This page is for campaign admins only.",
    404: "There is nothing here.",
    405: "This page cannot be used that way.",
    410: "This file is no longer on the server.",
    413: "What was sent is too large.",
    429: "Too many attempts. Wait a while and try again.",
    500: "Something went wrong on the server. The campaign's admin can find the details in the server log.",
    503: "The campaign database is unavailable right now: nothing was saved. Try again in a moment.",
}

csrf = CSRFProtect()
# what a database that cannot be written or reached raises (PostgreSQL's read-only transaction: InternalError; no
# pooled connection within the wait: the pool's TimeoutError), answered 503
DATABASE_ERRORS = (OperationalError, InternalError, PoolTimeout)


class OrjsonProvider(JSONProvider):
    """Flask's JSON through orjson: the job payloads (mask outlines) are the bulk of the traffic."""

    def dumps(self, obj: Any, **kwargs: Any) -> str:
        return orjson.dumps(obj).decode()

    def loads(self, s: str | bytes, **kwargs: Any) -> Any:
        return orjson.loads(s)

    def response(self, *args: Any, **kwargs: Any) -> Response:
        """``jsonify``: orjson's bytes are the body as they are (``dumps`` would decode them, the response encode)."""
        body = orjson.dumps(self._prepare_response_obj(args, kwargs))
        return self._app.response_class(body, mimetype="application/json")


def install(app: Flask, campaign: Campaign) -> None:
    """Serve ``campaign`` (JSON through orjson); check every request (session, then CSRF) and answer every error
    as the contract above says."""
    app.extensions[CAMPAIGN_KEY] = campaign
    app.json = OrjsonProvider(app)
    app.config.setdefault("WTF_CSRF_CHECK_DEFAULT", False)  # checked in _guard, after the session
    csrf.init_app(app)
    app.before_request(_guard)
    app.teardown_request(_end_request)
    app.register_error_handler(CSRFError, _csrf_failed)
    app.register_error_handler(HTTPException, _http_error)
    for error in DATABASE_ERRORS:
        app.register_error_handler(error, _database_unavailable)
    app.register_error_handler(InternalServerError, _internal_error)


def get_db() -> Campaign:
    """The campaign of the running app."""
    return current_app.extensions[CAMPAIGN_KEY]


def writes(view: Callable) -> Callable:
    """Mark a view whose request is one write transaction, session lookup included (see :func:`request_conn`)."""
    setattr(view, WRITES, True)
    return view


def request_conn() -> Connection:
    """The connection of a request marked with :func:`writes`, in its write transaction: the view commits it;
    what it did not commit is rolled back when the request ends."""
    return g.db_conn


def current_user() -> User | None:
    """The user of this request's live session (looked up in the campaign database), or None."""
    if "user" not in g:
        token = session.get(SESSION_KEY)
        campaign = get_db()
        bind = g.db_conn if "db_conn" in g else campaign.engine
        g.user = None if not isinstance(token, str) else session_user(
            bind, token, campaign.session_idle_seconds, campaign.session_lifetime_seconds)
    return g.user


def admin_required(view: Callable) -> Callable:
    """Answer 403 unless the logged-in user is an admin."""

    @functools.wraps(view)
    def wrapped(*args, **kwargs):
        user = current_user()
        if user is None or not user.is_admin:
            abort(403)
        return view(*args, **kwargs)

    return wrapped


def safe_next(target: str | None) -> str | None:
    """``target`` when it is a path on this site (no scheme, host or ``//``/``\\`` trick), else None."""
    if not target or not target.startswith("/") or target.startswith(("//", "/\\")):
        return None
    if any(ord(c) < 32 or c == "\\" for c in target):
        return None
    parts = urlsplit(target)
    return None if parts.scheme or parts.netloc else target


def wants_json() -> bool:
    """Whether this request is an API call (answered in JSON rather than with pages)."""
    return request.path.startswith("/api/")


def error_response(status: int, message: str, page_message: str | None = None) -> Response:
    """The answer to a failed request: JSON ``{"error": message}`` for the API, else the plain error page."""
    if wants_json():
        return make_response(jsonify(error=message), status)
    page_message = page_message or PAGE_MESSAGES.get(status, message)
    page = render_template("error.html", status=status, message=page_message)
    return make_response(page, status)


def _guard():
    """Before the view: the request's wait for the database begins (its waits together last at most the
    engine's, see :mod:`.db`); a writing view's connection begins its write transaction; then the session
    (for every endpoint but the public ones) and CSRF (for every unsafe method) are checked."""
    g.db_deadline = start_deadline(get_db().engine)
    if request.endpoint in PUBLIC_ENDPOINTS:
        if request.method not in SAFE_METHODS:
            csrf.protect()
        return None
    if getattr(current_app.view_functions.get(request.endpoint), WRITES, False):
        g.db_conn = get_db().engine.connect()
        begin_write(g.db_conn)  # before the session lookup, its first statement
    if current_user() is None:
        if "db_conn" in g:  # what the lookup wrote (an ended session's removal) stays
            g.db_conn.commit()
        if wants_json():
            return jsonify(error="session expired", login=url_for("auth.login", next=_page_of_call())), 401
        if request.method == "GET":
            return redirect(url_for("auth.login", next=request.full_path.rstrip("?")))
        flash("Your session has ended: log in again.")
        return redirect(url_for("auth.login"))
    if request.method not in SAFE_METHODS:
        csrf.protect()
    return None


def _end_request(_error: BaseException | None) -> None:
    """Return the request's connection to the pool (rolling back what was not committed); its wait ends."""
    conn = g.pop("db_conn", None)
    if conn is not None:
        conn.close()
    token = g.pop("db_deadline", None)
    if token is not None:
        end_deadline(token)


def _page_of_call() -> str:
    """The page an API call came from, to return to after logging in again."""
    referer = urlsplit(request.headers.get("Referer", ""))
    if referer.netloc == request.host and safe_next(referer.path):
        return referer.path
    if request.endpoint == "views.api_job" and request.view_args:
        return url_for("views.review", **request.view_args)
    return "/"


def _csrf_failed(error: CSRFError) -> Response:
    if wants_json():
        return jsonify(error=f"CSRF check failed: {error.description}"), 400
    return error_response(400, "CSRF check failed", "CSRF check failed: reload the page and try again.")


def _http_error(error: HTTPException) -> Response | HTTPException:
    if error.code is None or error.code < 400:
        return error
    response = error_response(error.code, (error.name or "error").lower())
    if error.code == 405 and error.valid_methods:
        response.headers["Allow"] = ", ".join(error.valid_methods)
    return response


def _database_unavailable(error: Exception) -> Response:
    """503 with ``Retry-After``: the database was locked past the request's wait, read-only or unreachable."""
    current_app.logger.error("database unavailable: %s", error)
    response = error_response(503, DATABASE_UNAVAILABLE)
    response.headers["Retry-After"] = str(math.ceil(wait_seconds(get_db().engine)))
    return response


def _internal_error(error: InternalServerError) -> Response:
    return error_response(500, "internal server error")
