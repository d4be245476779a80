"""The job queue: leasing (task, image) items to annotators, at most K per item, and who may see what."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy import Connection, Engine

from cocotasks.annotate.accounts import User
from cocotasks.annotate.db import is_postgres, lock_item, read_tx, sql, write_tx
from cocotasks.annotate.gold import claim_gold

DEFAULT_LEASE_SECONDS = 15 * 60
CANDIDATES_PER_TRY = 8
LOCKED_RETRY_SECONDS = 0.002


@dataclass(frozen=True)
class Item:
    """One (task, image) to annotate."""

    id: int
    task: int
    image_id: int


class Queue:
    """Leases and access to items (a part of :class:`~cocotasks.annotate.store.Store`)."""

    engine: Engine
    lease_seconds: float
    annotators_per_item: int

    def next_job(self, user_id: int, now: float | None = None) -> Item | None:
        """Lease the next (task, image) for this annotator (None: nothing left).

        An annotator keeps one lease at a time: asking again returns the same item with a renewed
        lease. New leases go to the unfinished items nearest completion (done + leased, below K) that
        the annotator has not done.
        """
        now = time.time() if now is None else now
        with write_tx(self.engine) as conn:
            conn.execute(sql("DELETE FROM leases WHERE expires_at <= :now"), {"now": now})
            renewed = conn.execute(
                sql("UPDATE leases SET expires_at = :e WHERE user_id = :u RETURNING item_id"),
                {"e": now + self.lease_seconds, "u": user_id},
            ).scalar()
            item_id = renewed if renewed is not None else claim_gold(conn, user_id, now, self.lease_seconds)
            if item_id is None:
                item_id = self._claim(conn, user_id, now)
            if item_id is None:
                return None
            row = conn.execute(sql("SELECT task, image_id FROM items WHERE id = :i"), {"i": item_id}).one()
        return Item(item_id, row.task, row.image_id)

    def _claim(self, conn: Connection, user_id: int, now: float) -> int | None:
        """Lease the best candidate item (see :func:`_candidates`).

        On PostgreSQL, a candidate locked by another transaction is passed over for the next one;
        only when every open item was passed over does the claim wait briefly and look again.
        Candidates found full under their lock are dropped.
        """
        k = self.annotators_per_item
        postgres = is_postgres(self.engine)
        passed: set[int] = set()  # locked by others (PostgreSQL) or found full
        locked = False
        while True:
            candidates = [c for c in _candidates(conn, user_id, k, CANDIDATES_PER_TRY + len(passed)) if c not in passed]
            if not candidates:
                if not locked:
                    return None
                time.sleep(LOCKED_RETRY_SECONDS)
                passed, locked = set(), False
                continue
            for item_id in candidates:
                if postgres:
                    passed.add(item_id)
                    if not lock_item(conn, item_id, skip_locked=True):
                        locked = True
                        continue
                    if not _has_room(conn, item_id, user_id, k, now):
                        continue
                conn.execute(
                    sql("INSERT INTO leases (item_id, user_id, expires_at) VALUES (:i, :u, :e)"),
                    {"i": item_id, "u": user_id, "e": now + self.lease_seconds},
                )
                return item_id

    def item_of(self, user: User, task: int, image_id: int) -> Item | None:
        """The item of (task, image) if it is this user's (leased or done) or the user is an admin."""
        with read_tx(self.engine) as conn:
            item_id = conn.execute(
                sql("SELECT id FROM items WHERE task = :t AND image_id = :i"), {"t": task, "i": image_id}
            ).scalar()
            if item_id is None or not (user.is_admin or _is_theirs(conn, user.id, item_id)):
                return None
        return Item(item_id, task, image_id)

    def may_see_image(self, user: User, image_id: int) -> bool:
        """Whether the user may load this image: an admin, one of their leased or done items shows it, or
        it is the picture of the item :func:`peek` foresees after their lease (to preload it)."""
        if user.is_admin:
            return True
        with read_tx(self.engine) as conn:
            row = conn.execute(
                sql(
                    "SELECT 1 FROM items i WHERE i.image_id = :img AND ("
                    "EXISTS (SELECT 1 FROM submissions s WHERE s.item_id = i.id AND s.user_id = :u) OR "
                    "EXISTS (SELECT 1 FROM leases l WHERE l.item_id = i.id AND l.user_id = :u))"
                ),
                {"img": image_id, "u": user.id},
            ).first()
            if row is not None:
                return True
            lease = conn.execute(sql("SELECT item_id FROM leases WHERE user_id = :u"), {"u": user.id}).scalar()
            foreseen = None if lease is None else peek(conn, user.id, self.annotators_per_item, lease)
        return foreseen is not None and foreseen.image_id == image_id

    def image_path(self, image_id: int) -> Path | None:
        """Where the image file of ``image_id`` lies."""
        with read_tx(self.engine) as conn:
            path = conn.execute(sql("SELECT path FROM images WHERE id = :i"), {"i": image_id}).scalar()
        return None if path is None else Path(path)

    def progress_of(self, user_id: int) -> dict:
        """This annotator's count of finished jobs and of items still open to them."""
        with read_tx(self.engine) as conn:
            return progress(conn, user_id, self.annotators_per_item)


def progress(conn: Connection, user_id: int, k: int) -> dict:
    """``{"done", "remaining"}``: the annotator's finished jobs and the unfinished items they have not done."""
    row = conn.execute(
        sql(
            "SELECT (SELECT COUNT(*) FROM submissions WHERE user_id = :u) AS done, "
            "(SELECT COUNT(*) FROM items WHERE done_count < :k + extra AND split <> 'gold') - "
            "(SELECT COUNT(*) FROM submissions s JOIN items i ON i.id = s.item_id "
            "WHERE s.user_id = :u AND i.done_count < :k + i.extra AND i.split <> 'gold') AS remaining"
        ),
        {"k": k, "u": user_id},
    ).one()
    return {"done": row.done, "remaining": row.remaining}


def _candidates(conn: Connection, user_id: int, k: int, limit: int) -> list[int]:
    """Items open to this user, the most loaded (done + leased, below K) first, then by id.

    Two index-friendly steps instead of one scan of every item: the few started items (some
    votes or a lease) are ranked by load; untouched items, all at load 0, follow in id order.
    """
    started = list(
        conn.execute(
            sql(
                "SELECT i.id FROM items i "
                "LEFT JOIN (SELECT item_id, COUNT(*) AS n FROM leases GROUP BY item_id) l ON l.item_id = i.id "
                "WHERE i.id IN (SELECT id FROM items WHERE done_count > 0 AND done_count < :k + extra "
                "UNION SELECT item_id FROM leases) "
                "AND i.done_count + COALESCE(l.n, 0) < :k + i.extra AND i.split <> 'gold' "
                "AND NOT EXISTS (SELECT 1 FROM submissions s WHERE s.item_id = i.id AND s.user_id = :u) "
                "ORDER BY i.done_count + COALESCE(l.n, 0) DESC, i.id LIMIT :limit"
            ),
            {"k": k, "u": user_id, "limit": limit},
        ).scalars()
    )
    if len(started) < limit:
        started += conn.execute(
            sql(
                "SELECT i.id FROM items i WHERE i.done_count = 0 AND i.split <> 'gold' "
                "AND NOT EXISTS (SELECT 1 FROM leases l WHERE l.item_id = i.id) "
                "ORDER BY i.id LIMIT :limit"
            ),
            {"limit": limit - len(started)},
        ).scalars()
    return started


def peek(conn: Connection, user_id: int, k: int, current: int) -> Item | None:
    """The item :meth:`Queue.next_job` would most likely lease this annotator after ``current``; takes no lease.

    The best candidate (see :func:`_candidates`) other than ``current``, read only; gold items are never
    foreseen (None when nothing is left).
    """
    item_id = next((i for i in _candidates(conn, user_id, k, 2) if i != current), None)
    if item_id is None:
        return None
    row = conn.execute(sql("SELECT task, image_id FROM items WHERE id = :i"), {"i": item_id}).one()
    return Item(item_id, row.task, row.image_id)


def _has_room(conn: Connection, item_id: int, user_id: int, k: int, now: float) -> bool:
    """Re-count under the item's row lock (PostgreSQL): below K, and neither done nor leased by this user.

    SQLite needs no re-count: its write transaction is exclusive, so the candidate query was exact.
    """
    row = conn.execute(
        sql(
            "SELECT i.done_count, i.extra, "
            "(SELECT COUNT(*) FROM leases l WHERE l.item_id = i.id AND l.expires_at > :now) AS leased, "
            "(SELECT COUNT(*) FROM submissions s WHERE s.item_id = i.id AND s.user_id = :u) AS mine "
            "FROM items i WHERE i.id = :i"
        ),
        {"i": item_id, "u": user_id, "now": now},
    ).one()
    return row.mine == 0 and row.done_count + row.leased < k + row.extra


def _is_theirs(conn: Connection, user_id: int, item_id: int) -> bool:
    return (
        conn.execute(
            sql(
                "SELECT 1 FROM submissions WHERE user_id = :u AND item_id = :i "
                "UNION ALL SELECT 1 FROM leases WHERE user_id = :u AND item_id = :i"
            ),
            {"u": user_id, "i": item_id},
        ).first()
        is not None
    )
