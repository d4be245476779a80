"""The login throttle: too many failed logins, and logins wait.

Counted in a sliding window: failures of one account from one address (a guessed password), a
higher ceiling from one address whatever the account (a lab behind one NAT address shares it, so one
annotator's typos do not lock the others out), and the same ceiling for one account from any address
(guesses spread over many addresses). A login attempt is checked and counted in one write transaction
(:func:`claim_login_attempt`), counted as a failure until it succeeds, so a burst of parallel
guesses is checked at most the limit's number of times. Failures are rows in the campaign database, so the limits
hold across gunicorn workers, servers and restarts, on SQLite and PostgreSQL alike.
"""

from __future__ import annotations

import math
import time

from sqlalchemy import Connection, Engine

from cocotasks.annotate.db import is_postgres, run, sql, write_tx

MAX_FAILURES = 10  # of one account from one address
MAX_FAILURES_SHARED = 100  # from one address (any account), and of one account (any address)
WINDOW_SECONDS = 15 * 60
THROTTLE_LOCK = 0x636F636F  # PostgreSQL's advisory lock key of the login throttle
LIMITS = ((("name", "address"), MAX_FAILURES), (("address",), MAX_FAILURES_SHARED), (("name",), MAX_FAILURES_SHARED))


def claim_login_attempt(engine: Engine, name: str, address: str, now: float | None = None) -> int | None:
    """Check and count one login attempt in one step: the seconds to wait (nothing counted), or None: go
    ahead, the attempt already counted as a failure (:func:`clear_failed_logins` forgets it on success)."""
    now = time.time() if now is None else now
    values = {"name": name[:120], "address": address[:64]}
    with write_tx(engine) as conn:
        if is_postgres(engine):  # attempts one at a time (SQLite's write transaction already is)
            run(conn, "SELECT pg_advisory_xact_lock(:k)", {"k": THROTTLE_LOCK})
        wait = max(_wait(conn, columns, most, values, now) for columns, most in LIMITS)
        if wait > 0:
            return math.ceil(wait)
        _record(conn, values["name"], values["address"], now)
    return None


def record_failed_login(engine: Engine, name: str, address: str, now: float | None = None) -> None:
    """Count one failed login of ``name`` from ``address`` (failures older than the window are swept)."""
    with write_tx(engine) as conn:
        _record(conn, name[:120], address[:64], time.time() if now is None else now)


def clear_failed_logins(engine: Engine, name: str) -> None:
    """Forget the account's failures (after a successful login or a new password); the address's stay."""
    with write_tx(engine) as conn:
        run(conn, "DELETE FROM login_failures WHERE name = :n", {"n": name[:120]})


def _record(conn: Connection, name: str, address: str, now: float) -> None:
    run(conn, "DELETE FROM login_failures WHERE at <= :t", {"t": now - WINDOW_SECONDS})
    run(conn, "INSERT INTO login_failures (name, address, at) VALUES (:n, :a, :t)", {"n": name, "a": address, "t": now})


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
