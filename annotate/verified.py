"""Signed values this process has already checked: the session cookie and the CSRF token of each browser.

A browser sends the same signed cookie and the same signed CSRF token with every request; checking
their HMAC signatures (itsdangerous) costs more than the rest of the session lookup. A value is
remembered only after its signature checked out, by its exact text and the key that signed it, with
the time it was signed, so an age limit still applies on every request. Only values that cannot be
changed in place are kept (the session's flashed messages, a list, are not), and the memo is bounded.
"""

from __future__ import annotations

import hmac
import threading
import time
from typing import Any

from flask import Flask, g, request, session
from flask.sessions import SecureCookieSession, SecureCookieSessionInterface
from flask_wtf.csrf import CSRFProtect
from itsdangerous import BadSignature

LIMIT = 4096  # values kept per process (a few per logged-in browser); past it the memo starts afresh
IMMUTABLE = (str, int, float, bool, type(None))

_memo: dict[tuple[Any, str], tuple[Any, float]] = {}
_lock = threading.Lock()


def recall(key: Any, value: str, max_age: float | None) -> Any:
    """What ``value`` (signed with ``key``) decoded to when it was last checked, or None (unknown or too old)."""
    hit = _memo.get((key, value))
    if hit is None or (max_age is not None and time.time() - hit[1] > max_age):
        return None
    return hit[0]


def remember(key: Any, value: str, decoded: Any, signed_at: float) -> None:
    """Keep what the checked ``value`` decoded to, unless that could be changed in place."""
    simple = all(isinstance(v, IMMUTABLE) for v in decoded.values()) if isinstance(decoded, dict) else True
    if not (simple and isinstance(decoded, IMMUTABLE + (dict,))):
        return
    with _lock:
        if len(_memo) >= LIMIT:
            _memo.clear()
        _memo[(key, value)] = (decoded, signed_at)


class SessionInterface(SecureCookieSessionInterface):
    """Flask's signed-cookie sessions, with a cookie already checked by this process not checked again."""

    def open_session(self, app: Flask, request) -> SecureCookieSession | None:
        value = request.cookies.get(self.get_cookie_name(app))
        if not value or not app.secret_key:
            return super().open_session(app, request)
        max_age = int(app.permanent_session_lifetime.total_seconds())
        key = ("session", app.secret_key, self.salt)
        data = recall(key, value, max_age)
        if data is not None:
            return self.session_class(data)
        try:
            data, signed_at = self.get_signing_serializer(app).loads(value, max_age=max_age, return_timestamp=True)
        except BadSignature:
            return self.session_class()
        remember(key, value, data, signed_at.timestamp())
        return self.session_class(data)


def protect(csrf: CSRFProtect, app: Flask) -> None:
    """Flask-WTF's CSRF check of this request, sparing the signature check of a JSON call's token header
    this process has already seen valid for this session (the check itself answers every failure).

    The short way applies only without a token age limit and off HTTPS (where Flask-WTF also checks the referrer).
    """
    config = app.config
    field = config["WTF_CSRF_FIELD_NAME"]
    short = request.is_json and not request.is_secure and config["WTF_CSRF_TIME_LIMIT"] is None
    token = next((request.headers.get(h) for h in config["WTF_CSRF_HEADERS"] if request.headers.get(h)), None)
    key = ("csrf", config.get("WTF_CSRF_SECRET_KEY") or app.secret_key, field)
    if short and token and request.method in config["WTF_CSRF_METHODS"]:
        raw = recall(key, token, None)
        expected = session.get(field)
        if isinstance(raw, str) and isinstance(expected, str) and hmac.compare_digest(raw, expected):
            g.csrf_valid = True
            return
    csrf.protect()
    if short and token and g.get("csrf_valid") and isinstance(session.get(field), str):
        remember(key, token, session[field], 0.0)
