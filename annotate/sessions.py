"""Login sessions kept in the campaign database, so that they can end: idle expiry, a lifetime, revocation.

The browser's (signed) cookie holds only a random token; the database holds its SHA-256, the user, and
when the session began and was last used. Every request looks its session up: a session past its idle
time or its lifetime, ended by logout, or revoked (password change, suspension) is gone at once, in
every worker and on every server of the campaign.
"""

from __future__ import annotations

import functools
import hashlib
import secrets
import time
from collections.abc import Callable

from sqlalchemy import Connection, Engine

from cocotasks.annotate.accounts import User
from cocotasks.annotate.db import first, read_tx, run, sql, write_tx

DEFAULT_IDLE_SECONDS = 8 * 3600
DEFAULT_LIFETIME_SECONDS = 24 * 3600
TOUCH_EVERY_SECONDS = 60.0  # how stale "last used" may get before a request writes it again


def _key(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


class Sessions:
    """Session records (a part of :class:`~cocotasks.annotate.store.Store`)."""

    engine: Engine
    session_idle_seconds: float
    session_lifetime_seconds: float

    def start_session(self, user_id: int, now: float | None = None) -> str:
        """Open a session for the user; returns the token for the cookie (sessions long over are swept)."""
        now = time.time() if now is None else now
        token = secrets.token_urlsafe(32)
        with write_tx(self.engine) as conn:
            conn.execute(
                sql("DELETE FROM sessions WHERE last_seen <= :idle OR created_at <= :born"),
                {"idle": now - self.session_idle_seconds, "born": now - self.session_lifetime_seconds},
            )
            conn.execute(
                sql("INSERT INTO sessions (id, user_id, created_at, last_seen) VALUES (:k, :u, :t, :t)"),
                {"k": _key(token), "u": user_id, "t": now},
            )
        return token

    def session_user(self, token: str, now: float | None = None) -> User | None:
        """The user of a live session (its last use recorded), or None: unknown, ended, idle, too old, suspended."""
        now = time.time() if now is None else now
        with read_tx(self.engine) as conn:  # one indexed lookup
            user, write = _look_up(conn, token, now, self.session_idle_seconds, self.session_lifetime_seconds)
        if write is not None:
            with write_tx(self.engine) as conn:
                write(conn)
        return user

    def session_user_in(self, conn: Connection, token: str, now: float | None = None) -> User | None:
        """:meth:`session_user` inside ``conn``'s write transaction (a writing request's only one)."""
        now = time.time() if now is None else now
        user, write = _look_up(conn, token, now, self.session_idle_seconds, self.session_lifetime_seconds)
        if write is not None:
            write(conn)
        return user

    def end_session(self, token: str) -> None:
        """End one session (logout)."""
        with write_tx(self.engine) as conn:
            _end(conn, _key(token))


def _end(conn: Connection, key: str) -> None:
    run(conn, "DELETE FROM sessions WHERE id = :k", {"k": key})


def _look_up(conn: Connection, token: str, now: float, idle: float, lifetime: float
             ) -> tuple[User | None, Callable[[Connection], None] | None]:
    """The session's user (None: no live session) and the write it needs, if any: ending it (idle or too old)
    or recording its use (at most every :data:`TOUCH_EVERY_SECONDS`)."""
    key = _key(token)
    row = first(
        conn,
        "SELECT s.created_at, s.last_seen, u.id, u.name, u.role FROM sessions s "
        "JOIN users u ON u.id = s.user_id WHERE s.id = :k AND u.suspended <> 1",
        {"k": key},
    )
    if row is None:
        return None, None
    created_at, last_seen, user_id, name, role = row
    if now - last_seen >= idle or now - created_at >= lifetime:
        return None, functools.partial(_end, key=key)
    if now - last_seen >= TOUCH_EVERY_SECONDS:
        return User(user_id, name, role), functools.partial(
            run, statement="UPDATE sessions SET last_seen = :t WHERE id = :k", params={"t": now, "k": key})
    return User(user_id, name, role), None
