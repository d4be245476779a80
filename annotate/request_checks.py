"""What every request passes before its view (a live session, then CSRF), and how failures are answered.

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

import math
from urllib.parse import urlsplit

from flask import (
    Flask,
    Response,
    current_app,
    flash,
    jsonify,
    make_response,
    redirect,
    render_template,
    request,
    url_for,
)
from flask_wtf.csrf import CSRFError, CSRFProtect
from sqlalchemy.exc import InternalError, OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeout
from werkzeug.exceptions import HTTPException, InternalServerError

from cocotasks.annotate.context import begin_request, commit_lookup, current_user, end_request, get_db, safe_next
from cocotasks.annotate.db import wait_seconds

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


def install(app: Flask) -> None:
    """Check every request (session, then CSRF) and answer every error as the contract above says."""
    app.config.setdefault("WTF_CSRF_CHECK_DEFAULT", False)  # checked in _guard, after the session
    csrf.init_app(app)
    app.before_request(_guard)
    app.teardown_request(end_request)
    app.register_error_handler(CSRFError, _csrf_failed)
    app.register_error_handler(HTTPException, _http_error)
    app.register_error_handler(OperationalError, _database_unavailable)
    app.register_error_handler(InternalError, _database_unavailable)  # PostgreSQL: a read-only transaction
    app.register_error_handler(PoolTimeout, _database_unavailable)  # no pooled connection within the wait
    app.register_error_handler(InternalServerError, _internal_error)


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
    if request.endpoint in PUBLIC_ENDPOINTS:
        if request.method not in SAFE_METHODS:
            csrf.protect()
        return None
    begin_request()
    if current_user() is None:
        commit_lookup()
        if wants_json():
            return jsonify(error="session expired", login=url_for("auth.login", next=_page_of_call())), 401
        if request.method == "GET":
            return redirect(url_for("auth.login", next=request.full_path.rstrip("?")))
        flash("Your session has ended: log in again.")
        return redirect(url_for("auth.login"))
    if request.method not in SAFE_METHODS:
        csrf.protect()
    return None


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
