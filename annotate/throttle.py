"""The login throttle: too many failed logins, and logins wait.

Counted in a sliding window: failures of one account from one address (a guessed password), a
higher ceiling from one address whatever the account (a lab behind one NAT address shares it, so one
annotator's typos do not lock the others out), and the same ceiling for one account from any address
(guesses spread over many addresses). Failures are rows in the campaign database, so the limits
hold across gunicorn workers, servers and restarts, on SQLite and PostgreSQL alike.
"""

from __future__ import annotations

import math
import time

from sqlalchemy import Connection, Engine

from cocotasks.annotate.db import read_tx, sql, write_tx

MAX_FAILURES = 10  # of one account from one address
MAX_FAILURES_SHARED = 100  # from one address (any account), and of one account (any address)
WINDOW_SECONDS = 15 * 60
LIMITS = ((("name", "address"), MAX_FAILURES), (("address",), MAX_FAILURES_SHARED), (("name",), MAX_FAILURES_SHARED))


class LoginThrottle:
    """Failed-login bookkeeping (a part of :class:`~cocotasks.annotate.store.Store`)."""

    engine: Engine

    def login_retry_after(self, name: str, address: str, now: float | None = None) -> int | None:
        """Seconds to wait before ``name`` may try again from ``address`` (see :data:`LIMITS`), or None: now."""
        now = time.time() if now is None else now
        values = {"name": name[:120], "address": address[:64]}
        with read_tx(self.engine) as conn:
            wait = max(_wait(conn, columns, most, values, now) for columns, most in LIMITS)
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


def _wait(conn: Connection, columns: tuple[str, ...], most: int, values: dict[str, str], now: float) -> float:
    """How long until fewer than ``most`` failures with these ``columns``' ``values`` lie inside the window."""
    match = " AND ".join(f"{column} = :{column}" for column in columns)
    times = list(
        conn.execute(
            sql(f"SELECT at FROM login_failures WHERE {match} AND at > :t ORDER BY at DESC LIMIT :n"),
            {**{column: values[column] for column in columns}, "t": now - WINDOW_SECONDS, "n": most},
        ).scalars()
    )
    return times[-1] + WINDOW_SECONDS - now if len(times) >= most else 0.0
