"""What a request works with: the app's campaign store and the logged-in user (the Flask tutorial's ``db``)."""

from __future__ import annotations

from flask import current_app, g, session

from cocotasks.annotate.accounts import User
from cocotasks.annotate.store import Store

STORE_KEY = "cocotasks_store"


def get_db() -> Store:
    """The campaign store of the running app."""
    return current_app.extensions[STORE_KEY]


def current_user() -> User | None:
    """The logged-in user of this request, or None."""
    if "user" not in g:
        user_id = session.get("user_id")
        g.user = get_db().user(user_id) if isinstance(user_id, int) else None
    return g.user
