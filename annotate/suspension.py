"""Suspending an annotator: no login, their votes leave aggregation and the K count, their items reopen.

The recount serves qualification's holding out too (:mod:`.qualification`): one filter, ``users.suspended = 0``.
"""

from __future__ import annotations

from sqlalchemy import Connection, Engine

from cocotasks.annotate.accounts import revoke_sessions
from cocotasks.annotate.db import is_postgres, scalar, sql, write_tx
from cocotasks.annotate.open_items import OPEN_ITEM_FILTER, add_open_items
from cocotasks.annotate.schema import DEFAULT_ANNOTATORS_PER_ITEM, HELD_OUT, setting
from cocotasks.io.errors import CocoTasksError
from cocotasks.qualification import NOT_QUALIFIED


def set_suspended(engine: Engine, name: str, suspended: bool) -> int:
    """Suspend (or restore) the user ``name``; returns how many items' vote counts changed.

    Their leases (and, on suspending, their sessions) end and their items are recounted (see
    :func:`recount_items_of`). Restoring an annotator whom qualification holds out leaves them held out.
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


def recount_items_of(conn: Connection, user_id: int) -> int:
    """After the user's votes began or ceased to count: end their leases and recount every item they voted on from
    the votes that count (``users.suspended = 0``), so that items they filled go back to the queue (or, when
    their votes count again, count them); returns how many items that was."""
    conn.execute(sql("DELETE FROM leases WHERE user_id = :u"), {"u": user_id})
    items = conn.execute(sql("SELECT item_id FROM submissions WHERE user_id = :u ORDER BY item_id"),
                         {"u": user_id}).scalars().all()
    if is_postgres(conn.engine) and items:  # lock first: the recount below then sees every committed vote
        conn.execute(sql("SELECT id FROM items WHERE id IN (SELECT item_id FROM submissions WHERE user_id = :u) "
                         "ORDER BY id FOR UPDATE"), {"u": user_id})
    k = int(setting(conn, "annotators_per_item", str(DEFAULT_ANNOTATORS_PER_ITEM)))
    open_before = _open_among_theirs(conn, user_id, k)
    conn.execute(
        sql("UPDATE items SET done_count = (SELECT COUNT(*) FROM submissions s JOIN users u ON u.id = s.user_id "
            "WHERE s.item_id = items.id AND u.suspended = 0) "
            "WHERE id IN (SELECT item_id FROM submissions WHERE user_id = :u)"),
        {"u": user_id},
    )
    add_open_items(conn, _open_among_theirs(conn, user_id, k) - open_before)
    return len(items)


def _open_among_theirs(conn: Connection, user_id: int, k: int) -> int:
    """How many of the items the user voted on are open (see :mod:`.open_items`)."""
    return scalar(conn, f"SELECT COUNT(*) FROM items WHERE {OPEN_ITEM_FILTER} "
                  "AND id IN (SELECT item_id FROM submissions WHERE user_id = :u)", {"k": k, "u": user_id})
