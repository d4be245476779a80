"""Suspending an annotator: no login, their votes leave aggregation and the K count, their items reopen.

The recount (:func:`~cocotasks.annotate.submissions.recount_items_of`) serves qualification's holding out too:
one filter, ``users.suspended = 0``.
"""

from __future__ import annotations

from sqlalchemy import Engine

from cocotasks.annotate.accounts import revoke_sessions
from cocotasks.annotate.db import sql, write_tx
from cocotasks.annotate.schema import HELD_OUT
from cocotasks.annotate.submissions import recount_items_of
from cocotasks.io.errors import CocoTasksError
from cocotasks.qualification import NOT_QUALIFIED


def set_suspended(engine: Engine, name: str, suspended: bool) -> int:
    """Suspend (or restore) the user ``name``; returns how many items' vote counts changed.

    Their leases (and, on suspending, their sessions) end and their items are recounted (see
    :func:`~cocotasks.annotate.submissions.recount_items_of`). Restoring an annotator whom qualification holds
    out leaves them held out.
    """
    with write_tx(engine) as conn:
        user_id = conn.execute(sql("SELECT id FROM users WHERE name = :n"), {"n": name}).scalar()
        if user_id is None:
            raise CocoTasksError(f"no user named {name!r}")
        conn.execute(sql("UPDATE users SET suspended = CASE WHEN :s = 1 THEN 1 WHEN qualification = :nq THEN :h "
                         "ELSE 0 END WHERE id = :u"),
                     {"s": int(suspended), "u": user_id, "nq": NOT_QUALIFIED, "h": HELD_OUT})
        if suspended:  # their sessions end at once
            revoke_sessions(conn, user_id)
        return recount_items_of(conn, user_id)
