"""Gold items: (task, image) pairs with known answers, served like any job at a set rate and never exported.

They are rows of ``items`` with the split ``gold`` (so that a (task, image) is either gold or part of
the campaign, never both), their answers in ``gold_answers``; :mod:`.gold_import` brings them in.
"""

from __future__ import annotations

from sqlalchemy import Connection

from cocotasks.annotate.db import first, run, scalar, sql
from cocotasks.annotate.schema import GOLD, current_setting


def claim_gold(conn: Connection, user_id: int, now: float, lease_seconds: float) -> int | None:
    """Lease a gold item when one is due: while the annotator's gold jobs are below rate × (jobs + 1).

    None when none is due or none is left (see :func:`lease_gold`).
    """
    rate = float(current_setting(conn, "gold_rate", "0"))
    if rate <= 0:
        return None
    done, gold = first(conn, "SELECT COUNT(*), SUM(CASE WHEN i.split = :g THEN 1 ELSE 0 END) FROM submissions s "
                       "JOIN items i ON i.id = s.item_id WHERE s.user_id = :u", {"u": user_id, "g": GOLD})
    if (gold or 0) >= rate * (done + 1):
        return None
    return lease_gold(conn, user_id, now, lease_seconds)


def lease_gold(conn: Connection, user_id: int, now: float, lease_seconds: float) -> int | None:
    """Lease the annotator's next gold item (each meets them in their own order); None when none is left to them."""
    item_id = scalar(conn, "SELECT i.id FROM items i WHERE i.split = :g "
                     "AND NOT EXISTS (SELECT 1 FROM submissions s WHERE s.item_id = i.id AND s.user_id = :u) "
                     "ORDER BY (i.id * 7919 + :u * 104729) % 1000003, i.id LIMIT 1", {"g": GOLD, "u": user_id})
    if item_id is not None:
        run(conn, "INSERT INTO leases (item_id, user_id, expires_at) VALUES (:i, :u, :e)",
            {"i": item_id, "u": user_id, "e": now + lease_seconds})
    return item_id


def gold_answers(conn: Connection) -> dict[tuple[int, int, int], int]:
    """Known answers: ``{(task, image_id, ann_id): 0|1}``."""
    return {(t, i, a): label for t, i, a, label in conn.execute(
        sql("SELECT i.task, i.image_id, g.ann_id, g.label FROM gold_answers g JOIN items i ON i.id = g.item_id"))}
