"""What a request works with: the app's campaign store and the logged-in user (the Flask tutorial's ``db``)."""

from __future__ import annotations

from flask import current_app, g, session

from cocotasks.annotate.accounts import User
from cocotasks.annotate.store import Store

STORE_KEY = "cocotasks_store"
SESSION_KEY = "sid"  # the cookie's session token (see :mod:`cocotasks.annotate.sessions`)


def get_db() -> Store:
    """The campaign store of the running app."""
    return current_app.extensions[STORE_KEY]


def current_user() -> User | None:
    """The user of this request's live session (looked up in the campaign database), or None."""
    if "user" not in g:
        token = session.get(SESSION_KEY)
        g.user = get_db().session_user(token) if isinstance(token, str) else None
    return g.user
