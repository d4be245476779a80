"""Login sessions kept in the campaign database, so that they can end: idle expiry, a lifetime, revocation.

The browser's (signed) cookie holds only a random token; the database holds its SHA-256, the user, and
when the session began and was last used. Every request looks its session up: a session past its idle
time or its lifetime, ended by logout, or revoked (password change, suspension) is gone at once, in
every worker and on every server of the campaign.
"""

from __future__ import annotations

import hashlib
import secrets
import time

from sqlalchemy import Connection, Engine

from cocotasks.annotate.accounts import User
from cocotasks.annotate.db import first, read_tx, run, write_tx

TOUCH_EVERY_SECONDS = 60.0  # how stale "last used" may get before a request writes it again
END, TOUCH = "end", "touch"  # the writes a lookup may need: end the session, record its use


def _key(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


def start_session(engine: Engine, user_id: int, idle_seconds: float, lifetime_seconds: float,
                  now: float | None = None) -> str:
    """Open a session for the user; returns the token for the cookie (sessions long over are swept)."""
    now = time.time() if now is None else now
    token = secrets.token_urlsafe(32)
    with write_tx(engine) as conn:
        run(conn, "DELETE FROM sessions WHERE last_seen <= :idle OR created_at <= :born",
            {"idle": now - idle_seconds, "born": now - lifetime_seconds})
        run(conn, "INSERT INTO sessions (id, user_id, created_at, last_seen) VALUES (:k, :u, :t, :t)",
            {"k": _key(token), "u": user_id, "t": now})
    return token


def session_user(bind: Engine | Connection, token: str, idle_seconds: float, lifetime_seconds: float,
                 now: float | None = None) -> User | None:
    """The user of a live session (its last use recorded), or None: unknown, ended, idle, too old, suspended.

    On a connection: inside its write transaction (a writing request's only one); on an engine: a read
    transaction, then a write one only when the session ends or its use is recorded.
    """
    now = time.time() if now is None else now
    key = _key(token)
    if isinstance(bind, Connection):
        user, write = _look_up(bind, key, now, idle_seconds, lifetime_seconds)
        _write(bind, key, write, now)
        return user
    with read_tx(bind) as conn:  # one indexed lookup
        user, write = _look_up(conn, key, now, idle_seconds, lifetime_seconds)
    if write is not None:
        with write_tx(bind) as conn:
            _write(conn, key, write, now)
    return user


def end_session(engine: Engine, token: str) -> None:
    """End one session (logout)."""
    with write_tx(engine) as conn:
        _write(conn, _key(token), END, time.time())


def _look_up(conn: Connection, key: str, now: float, idle: float, lifetime: float) -> tuple[User | None, str | None]:
    """The session's user (None: no live session) and the write it needs, if any: :data:`END` (idle or too
    old) or :data:`TOUCH` (its use recorded at most every :data:`TOUCH_EVERY_SECONDS`)."""
    row = first(
        conn,
        "SELECT s.created_at, s.last_seen, u.id, u.name, u.role FROM sessions s "
        "JOIN users u ON u.id = s.user_id WHERE s.id = :k AND u.suspended <> 1",
        {"k": key},
        columns=5,
    )
    if row is None:
        return None, None
    created_at, last_seen, user_id, name, role = row
    if now - last_seen >= idle or now - created_at >= lifetime:
        return None, END
    return User(user_id, name, role), TOUCH if now - last_seen >= TOUCH_EVERY_SECONDS else None


def _write(conn: Connection, key: str, write: str | None, now: float) -> None:
    if write == END:
        run(conn, "DELETE FROM sessions WHERE id = :k", {"k": key})
    elif write == TOUCH:
        run(conn, "UPDATE sessions SET last_seen = :t WHERE id = :k", {"t": now, "k": key})
