"""Suspending an annotator: no login, their votes leave aggregation and the K count, their items reopen."""

from __future__ import annotations

from sqlalchemy import Engine

from cocotasks.annotate.db import is_postgres, sql, write_tx
from cocotasks.errors import CocoTasksError


def set_suspended(engine: Engine, name: str, suspended: bool) -> int:
    """Suspend (or restore) the user ``name``; returns how many items' vote counts changed.

    Their leases (and, on suspending, their sessions) end and every item they voted on is recounted
    from the votes of annotators who are not suspended, so that items they filled go back to the queue
    (or, on restoring, count them again).
    """
    with write_tx(engine) as conn:
        user_id = conn.execute(sql("SELECT id FROM users WHERE name = :n"), {"n": name}).scalar()
        if user_id is None:
            raise CocoTasksError(f"no user named {name!r}")
        conn.execute(sql("UPDATE users SET suspended = :s WHERE id = :u"), {"s": int(suspended), "u": user_id})
        conn.execute(sql("DELETE FROM leases WHERE user_id = :u"), {"u": user_id})
        if suspended:  # their sessions end at once
            conn.execute(sql("DELETE FROM sessions WHERE user_id = :u"), {"u": user_id})
        items = conn.execute(sql("SELECT item_id FROM submissions WHERE user_id = :u ORDER BY item_id"),
                             {"u": user_id}).scalars().all()
        if is_postgres(engine) and items:  # lock first: the recount below then sees every committed vote
            conn.execute(sql("SELECT id FROM items WHERE id IN (SELECT item_id FROM submissions WHERE user_id = :u) "
                             "ORDER BY id FOR UPDATE"), {"u": user_id})
        conn.execute(
            sql("UPDATE items SET done_count = (SELECT COUNT(*) FROM submissions s JOIN users u ON u.id = s.user_id "
                "WHERE s.item_id = items.id AND u.suspended = 0) "
                "WHERE id IN (SELECT item_id FROM submissions WHERE user_id = :u)"),
            {"u": user_id},
        )
    return len(items)
