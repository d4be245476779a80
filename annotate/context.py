"""What a request works with: the app's campaign store, the logged-in user (the Flask tutorial's ``db``), for a
view that writes the request's one connection and transaction, the admin check and safe redirects."""

from __future__ import annotations

import functools
from collections.abc import Callable
from urllib.parse import urlsplit

from flask import abort, current_app, g, request, session
from sqlalchemy import Connection

from cocotasks.annotate.accounts import User
from cocotasks.annotate.db import begin_write
from cocotasks.annotate.store import Store

STORE_KEY = "cocotasks_store"
SESSION_KEY = "sid"  # the cookie's session token (see :mod:`cocotasks.annotate.sessions`)
WRITES = "cocotasks_writes"  # the attribute :func:`writes` sets on a view


def get_db() -> Store:
    """The campaign store of the running app."""
    return current_app.extensions[STORE_KEY]


def writes(view: Callable) -> Callable:
    """Mark a view whose request is one write transaction, session lookup included (see :func:`request_conn`)."""
    setattr(view, WRITES, True)
    return view


def begin_request() -> None:
    """For a view marked with :func:`writes`: check out the request's connection and begin its write transaction
    (before the session lookup, its first statement)."""
    if getattr(current_app.view_functions.get(request.endpoint), WRITES, False):
        g.db_conn = get_db().engine.connect()
        begin_write(g.db_conn)


def request_conn() -> Connection:
    """The connection of a request marked with :func:`writes`, in its write transaction: the view commits it;
    what it did not commit is rolled back when the request ends (:func:`end_request`)."""
    return g.db_conn


def commit_lookup() -> None:
    """Commit what a writing request's session lookup wrote (an ended session's removal) when the request
    stops before its view (a 401 or a redirect to the login page)."""
    conn = g.get("db_conn")
    if conn is not None:
        conn.commit()


def end_request(_error: BaseException | None = None) -> None:
    """Return the request's connection to the pool (rolling back what was not committed)."""
    conn = g.pop("db_conn", None)
    if conn is not None:
        conn.close()


def current_user() -> User | None:
    """The user of this request's live session (looked up in the campaign database), or None."""
    if "user" not in g:
        token = session.get(SESSION_KEY)
        if not isinstance(token, str):
            g.user = None
        elif "db_conn" in g:
            g.user = get_db().session_user_in(g.db_conn, token)
        else:
            g.user = get_db().session_user(token)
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
