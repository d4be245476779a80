"""The login throttle: too many failed logins for one account or from one address, and logins wait.

Failures are rows in the campaign database, so the limit holds across gunicorn workers, servers and
restarts, on SQLite and PostgreSQL alike.
"""

from __future__ import annotations

import math
import time

from sqlalchemy import Connection, Engine

from cocotasks.annotate.db import read_tx, sql, write_tx

MAX_FAILURES = 10
WINDOW_SECONDS = 15 * 60


class LoginThrottle:
    """Failed-login bookkeeping (a part of :class:`~cocotasks.annotate.store.Store`)."""

    engine: Engine

    def login_retry_after(self, name: str, address: str, now: float | None = None) -> int | None:
        """Seconds to wait before this account or address may try again, or None when it may now."""
        now = time.time() if now is None else now
        with read_tx(self.engine) as conn:
            waits = [_wait(conn, column, value, now) for column, value in (("name", name), ("address", address))]
        wait = max(waits)
        return math.ceil(wait) if wait > 0 else None

    def record_failed_login(self, name: str, address: str, now: float | None = None) -> None:
        """Count one failed login of ``name`` from ``address`` (failures older than the window are swept)."""
        now = time.time() if now is None else now
        with write_tx(self.engine) as conn:
            conn.execute(sql("DELETE FROM login_failures WHERE at <= :t"), {"t": now - WINDOW_SECONDS})
            conn.execute(
                sql("INSERT INTO login_failures (name, address, at) VALUES (:n, :a, :t)"),
                {"n": name[:120], "a": address[:64], "t": now},
            )

    def clear_failed_logins(self, name: str) -> None:
        """Forget the account's failures (after a successful login or a new password); the address's stay."""
        with write_tx(self.engine) as conn:
            conn.execute(sql("DELETE FROM login_failures WHERE name = :n"), {"n": name[:120]})


def _wait(conn: Connection, column: str, value: str, now: float) -> float:
    """How long until fewer than MAX_FAILURES failures of ``column = value`` lie inside the window."""
    times = list(
        conn.execute(
            sql(f"SELECT at FROM login_failures WHERE {column} = :v AND at > :t ORDER BY at DESC LIMIT :n"),
            {"v": value[:120], "t": now - WINDOW_SECONDS, "n": MAX_FAILURES},
        ).scalars()
    )
    return times[-1] + WINDOW_SECONDS - now if len(times) >= MAX_FAILURES else 0.0
