"""Campaign users: adding them with hashed passwords, changing a password, checking a login."""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass

from sqlalchemy import Connection, Engine
from sqlalchemy.exc import IntegrityError
from werkzeug.security import check_password_hash, generate_password_hash

from cocotasks.annotate.db import read_tx, run, sql, write_tx
from cocotasks.io.errors import CocoTasksError

ROLES = ("annotator", "admin")
MIN_PASSWORD_LENGTH = 8
UNUSABLE_PASSWORD = "!"  # never matches a hash: users made for simulations cannot log in


@functools.cache
def _decoy_hash() -> str:
    return generate_password_hash("decoy password of no user")


def _hashed(password: str) -> str:
    if len(password) < MIN_PASSWORD_LENGTH:
        raise CocoTasksError(f"password must be at least {MIN_PASSWORD_LENGTH} characters")
    return generate_password_hash(password)


def revoke_sessions(conn: Connection, user_id: int) -> int:
    """End every login session of the user (a new password, a suspension); how many there were."""
    return run(conn, "DELETE FROM sessions WHERE user_id = :u", {"u": user_id})


@dataclass(frozen=True)
class User:
    """A campaign user."""

    id: int
    name: str
    role: str

    @property
    def is_admin(self) -> bool:
        """Whether the user may see the admin pages."""
        return self.role == "admin"


def add_user(engine: Engine, name: str, role: str = "annotator", password: str | None = None) -> User:
    """Add a user; the password is stored hashed (``None``: a user that cannot log in)."""
    name = name.strip()
    if not name or len(name) > 120:
        raise CocoTasksError("user name must be 1 to 120 characters")
    if role not in ROLES:
        raise CocoTasksError(f"role must be one of {', '.join(ROLES)}, got {role!r}")
    hashed = UNUSABLE_PASSWORD if password is None else _hashed(password)
    try:
        with write_tx(engine) as conn:
            user_id = conn.execute(
                sql(
                    "INSERT INTO users (name, role, password_hash, created_at) VALUES (:n, :r, :h, :t) RETURNING id"
                ),
                {"n": name, "r": role, "h": hashed, "t": time.time()},
            ).scalar_one()
    except IntegrityError:
        raise CocoTasksError(f"user {name!r} already exists") from None
    return User(user_id, name, role)

def set_password(engine: Engine, name: str, password: str) -> User:
    """Give the user a new password; every session of theirs ends and their failed logins are forgotten."""
    hashed = _hashed(password)
    with write_tx(engine) as conn:
        row = conn.execute(
            sql("UPDATE users SET password_hash = :h WHERE name = :n RETURNING id, name, role"),
            {"h": hashed, "n": name},
        ).first()
        if row is None:
            raise CocoTasksError(f"no user named {name!r}")
        revoke_sessions(conn, row.id)
        conn.execute(sql("DELETE FROM login_failures WHERE name = :n"), {"n": name})
    return User(row.id, row.name, row.role)

def add_annotators(engine: Engine, count: int, prefix: str = "annotator") -> list[User]:
    """Add ``count`` simulated annotators (``prefix1``, ``prefix2``, ...) without passwords."""
    return [add_user(engine, f"{prefix}{n}", "annotator") for n in range(1, count + 1)]

def users(engine: Engine) -> list[dict]:
    """Every user with role and number of submissions."""
    with read_tx(engine) as conn:
        rows = conn.execute(
            sql(
                "SELECT u.id, u.name, u.role, COUNT(s.id) AS submitted FROM users u "
                "LEFT JOIN submissions s ON s.user_id = u.id GROUP BY u.id, u.name, u.role ORDER BY u.name"
            )
        ).mappings()
        return [dict(r) for r in rows]

def authenticate(engine: Engine, name: str, password: str) -> User | None:
    """The user when ``password`` matches and they are not suspended, else None."""
    with read_tx(engine) as conn:
        row = conn.execute(
            sql("SELECT id, name, role, password_hash FROM users WHERE name = :n AND suspended <> 1"), {"n": name}
        ).first()
    if row is None or row.password_hash == UNUSABLE_PASSWORD:
        check_password_hash(_decoy_hash(), password)  # as slow as a real check: names cannot be probed
        return None
    return User(row.id, row.name, row.role) if check_password_hash(row.password_hash, password) else None
