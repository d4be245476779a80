"""The job queue: leasing (task, image) items to annotators, at most K per item, and who may see what."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy import Connection, Engine

from cocotasks.annotate.accounts import User
from cocotasks.annotate.db import chained, first, lock_item, read_tx, rows, scalar
from cocotasks.annotate.open_items import OPEN_ITEM_FILTER, OPEN_ITEMS, open_item_filter
from cocotasks.annotate.qualification import HeldOut, claim_first_job

DEFAULT_LEASE_SECONDS = 15 * 60
CANDIDATES_PER_TRY = 8
LOCKED_RETRY_SECONDS = 0.002

SWEEP_EXPIRED = "DELETE FROM leases WHERE expires_at <= :now"
RENEW = "UPDATE leases SET expires_at = :e WHERE user_id = :u AND expires_at > :now RETURNING item_id"
# a new lease on item :i, taken only while it has room: below K + extra (done + live leases) and not done by :u;
# on PostgreSQL read under the item's row lock, so the count is exact (SQLite's write transaction is exclusive)
LEASE_IF_ROOM = (
    "INSERT INTO leases (item_id, user_id, expires_at) SELECT i.id, :u, :e FROM items i WHERE i.id = :i "
    "AND i.done_count + (SELECT COUNT(*) FROM leases l WHERE l.item_id = i.id AND l.expires_at > :now) < :k + i.extra "
    "AND NOT EXISTS (SELECT 1 FROM submissions s WHERE s.item_id = i.id AND s.user_id = :u) RETURNING item_id"
)


@dataclass(frozen=True)
class Item:
    """One (task, image) to annotate."""

    id: int
    task: int
    image_id: int


@dataclass(frozen=True)
class Lease:
    """What :meth:`Queue.lease_next` leased (None: nothing left), and the candidates ranked after it.

    ``after`` is None when those are unknown (a renewed or gold lease, or a candidate list cut at its limit).
    A new lease from the candidates also knows, read with them, how many objects its image has and the
    annotator's :func:`progress` (None: a renewed or gold lease).
    """

    item: Item | None
    after: list[Item] | None
    objects: int | None = None
    progress: dict | None = None


class Queue:
    """Leases and access to items (a part of :class:`~cocotasks.annotate.store.Store`)."""

    engine: Engine
    lease_seconds: float
    annotators_per_item: int

    def lease_next(self, conn: Connection, user_id: int, now: float) -> Lease:
        """Lease the next (task, image) for this annotator inside ``conn``'s write transaction (see :class:`Lease`).

        An annotator keeps one lease at a time: asking again returns the same item with a renewed
        lease. New leases go to the unfinished items nearest completion (done + leased, below K) that
        the annotator has not done. Expired leases are swept first (in the renewal's round trip).
        """
        params = {"now": now, "e": now + self.lease_seconds, "u": user_id}
        renewed = chained(conn, [SWEEP_EXPIRED], RENEW, params)  # disjoint rows: expired and live leases
        try:  # gold first: qualification's, or due at the gold rate
            item_id = renewed[0][0] if renewed else claim_first_job(conn, user_id, now, self.lease_seconds)
        except HeldOut:
            return Lease(None, [])
        if item_id is None:
            return self._claim(conn, user_id, now)
        task, image_id = first(conn, "SELECT task, image_id FROM items WHERE id = :i", {"i": item_id})
        return Lease(Item(item_id, task, image_id), None)

    def _claim(self, conn: Connection, user_id: int, now: float) -> Lease:
        """Lease the best candidate item (see :func:`_candidates`) that still has room under its lock.

        On PostgreSQL, a candidate locked by another transaction is passed over for the next one;
        only when every open item was passed over does the claim wait briefly and look again.
        Candidates found full under their lock are dropped. (SQLite's write transaction is exclusive:
        its first candidate always has room.)
        """
        k = self.annotators_per_item
        params = {"u": user_id, "e": now + self.lease_seconds, "now": now, "k": k}
        passed: set[int] = set()  # locked by others (PostgreSQL) or found full
        locked = False
        while True:
            limit = CANDIDATES_PER_TRY + len(passed)
            found, objects, known = _candidates(conn, user_id, k, limit)
            candidates = [c for c in found if c.id not in passed]
            if not candidates:
                if not locked:
                    return Lease(None, [])
                time.sleep(LOCKED_RETRY_SECONDS)
                passed, locked = set(), False
                continue
            for n, item in enumerate(candidates):
                passed.add(item.id)
                if not lock_item(conn, item.id, skip_locked=True):
                    locked = True
                    continue
                if not rows(conn, LEASE_IF_ROOM, {**params, "i": item.id}):
                    continue
                after = candidates[n + 1 :]  # its first is the foreseen next job, unless the list was cut just here
                return Lease(item, after if after or len(found) < limit else None, objects[item.id], known)

    def item_of(self, user: User, task: int, image_id: int) -> Item | None:
        """The item of (task, image) if it is this user's (leased or done) or the user is an admin."""
        with read_tx(self.engine) as conn:
            item_id = scalar(conn, "SELECT id FROM items WHERE task = :t AND image_id = :i", {"t": task, "i": image_id})
            if item_id is None or not (user.is_admin or _is_theirs(conn, user.id, item_id)):
                return None
        return Item(item_id, task, image_id)

    def may_see_image(self, user: User, image_id: int) -> bool:
        """Whether the user may load this image: an admin, one of their leased or done items shows it, or
        it is the picture of the item :func:`peek` foresees after their lease (to preload it)."""
        if user.is_admin:
            return True
        with read_tx(self.engine) as conn:
            row = first(
                conn,
                "SELECT 1 FROM items i WHERE i.image_id = :img AND ("
                "EXISTS (SELECT 1 FROM submissions s WHERE s.item_id = i.id AND s.user_id = :u) OR "
                "EXISTS (SELECT 1 FROM leases l WHERE l.item_id = i.id AND l.user_id = :u))",
                {"img": image_id, "u": user.id},
            )
            if row is not None:
                return True
            lease = scalar(conn, "SELECT item_id FROM leases WHERE user_id = :u", {"u": user.id})
            foreseen = None if lease is None else peek(conn, user.id, self.annotators_per_item, lease)
        return foreseen is not None and foreseen.image_id == image_id

    def image_path(self, image_id: int) -> Path | None:
        """Where the image file of ``image_id`` lies."""
        with read_tx(self.engine) as conn:
            path = scalar(conn, "SELECT path FROM images WHERE id = :i", {"i": image_id})
        return None if path is None else Path(path)

    def progress_of(self, user_id: int) -> dict:
        """This annotator's count of finished jobs and of items still open to them."""
        with read_tx(self.engine) as conn:
            return progress(conn, user_id, self.annotators_per_item)


PROGRESS_COLUMNS = (  # the columns of progress(), for statements that read more beside them (:u, :k)
    "(SELECT COUNT(*) FROM submissions WHERE user_id = :u) AS done, "
    f"(SELECT value FROM counters WHERE name = '{OPEN_ITEMS}') - "
    "(SELECT COUNT(*) FROM submissions s JOIN items i ON i.id = s.item_id "
    f"WHERE s.user_id = :u AND {open_item_filter('i')}) AS remaining"
)


def progress(conn: Connection, user_id: int, k: int) -> dict:
    """``{"done", "remaining"}``: the annotator's finished jobs and the unfinished items they have not done.

    The campaign's open items are a stored count (see :mod:`.open_items`), not a scan of every item.
    """
    done, remaining = first(conn, f"SELECT {PROGRESS_COLUMNS}", {"k": k, "u": user_id})
    return {"done": done, "remaining": remaining}


def _candidates(conn: Connection, user_id: int, k: int, limit: int) -> tuple[list[Item], dict[int, int], dict | None]:
    """Items open to this user, the most loaded (done + leased, below K) first, then by id; per item id, how many
    objects its image has; and the user's :func:`progress` (None when no item is open to them).

    Two index-friendly parts of one statement instead of a scan of every item: the few started items
    (some votes or a lease) ranked by load; then untouched items, all at load 0, in id order. The open
    started items are a range of ``ix_items_started`` (finished ones lie above it), so the cost does
    not grow with the finished part of the campaign.
    """
    found = rows(conn, CANDIDATES, {"k": k, "u": user_id, "limit": limit})
    known = {"done": found[0].done, "remaining": found[0].remaining} if found else None
    return [Item(*row[:3]) for row in found], {row.id: row.objects for row in found}, known


CANDIDATES = (  # (id, task, image_id, objects, done, remaining) of the items open to :u, best first; :k, :limit
    "SELECT id, task, image_id, (SELECT COUNT(*) FROM objects o WHERE o.image_id = candidates.image_id) AS objects, "
    f"{PROGRESS_COLUMNS} FROM ("
    "SELECT * FROM (SELECT 0 AS part, i.done_count + COALESCE(l.n, 0) AS occupied, i.id, i.task, i.image_id "
    "FROM items i "
    "LEFT JOIN (SELECT item_id, COUNT(*) AS n FROM leases GROUP BY item_id) l ON l.item_id = i.id "
    f"WHERE i.id IN (SELECT id FROM items WHERE done_count > 0 AND {OPEN_ITEM_FILTER} "
    "UNION SELECT item_id FROM leases) "
    "AND i.done_count + COALESCE(l.n, 0) < :k + i.extra AND i.split <> 'gold' "
    "AND NOT EXISTS (SELECT 1 FROM submissions s WHERE s.item_id = i.id AND s.user_id = :u) "
    "ORDER BY occupied DESC, i.id LIMIT :limit) started "
    "UNION ALL SELECT * FROM (SELECT 1 AS part, 0 AS occupied, i.id, i.task, i.image_id FROM items i "
    "WHERE i.done_count = 0 AND i.split <> 'gold' AND NOT EXISTS (SELECT 1 FROM leases l WHERE l.item_id = i.id) "
    "ORDER BY i.id LIMIT :limit) untouched"
    ") candidates ORDER BY part, occupied DESC, id LIMIT :limit"
)


def peek(conn: Connection, user_id: int, k: int, current: int) -> Item | None:
    """The item :meth:`Queue.lease_next` would most likely lease this annotator after ``current``; takes no lease.

    The best candidate (see :func:`_candidates`) other than ``current``, read only; gold items are never
    foreseen (None when nothing is left).
    """
    return next((item for item in _candidates(conn, user_id, k, 2)[0] if item.id != current), None)


def _is_theirs(conn: Connection, user_id: int, item_id: int) -> bool:
    return (
        first(
            conn,
            "SELECT 1 FROM submissions WHERE user_id = :u AND item_id = :i "
            "UNION ALL SELECT 1 FROM leases WHERE user_id = :u AND item_id = :i",
            {"u": user_id, "i": item_id},
        )
        is not None
    )
