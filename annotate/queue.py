"""The job queue: leasing (task, image) items to annotators, at most K per item, gold items at their rate and
for qualification, and who may see what.

Gold items are rows of ``items`` with the split ``gold`` (so that a (task, image) is either gold or part of
the campaign, never both), their answers in ``gold_answers``; :mod:`.gold_import` brings them in.

Qualification (``init --qualification N --qualification-pass P``, the rest in :mod:`.qualification`): a new
annotator's first N jobs are gold items, leased before any live one (:func:`claim_first_job`). At the submission
that completes them they are scored (:func:`~cocotasks.annotate.submissions.settle_qualification`) and the state
is stored on their user row: *qualified* (score ≥ P) or *not qualified*; ``NULL`` while in progress. Whoever is
not qualified is held out: ``users.suspended`` = :data:`~cocotasks.annotate.schema.HELD_OUT`, the one flag that
takes votes out of the K count, the export, the quality table and every aggregation; they log in but get no job.
A campaign with G < N gold items scores each annotator on all G; with none, qualification cannot start and
annotators in progress get no job until gold items are imported.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy import Connection, Engine

from cocotasks.annotate.accounts import User
from cocotasks.annotate.db import (
    chained,
    current_setting,
    first,
    is_postgres,
    lock_item,
    qualification_rule,
    read_tx,
    rows,
    run,
    scalar,
)
from cocotasks.annotate.schema import GOLD, OPEN_ITEMS, not_gold, open_item_filter
from cocotasks.annotate.submissions import settle_qualification
from cocotasks.qualification import ADMITTED, QUALIFIED, next_job_is_gold

CANDIDATES_PER_TRY = 8
# the user's stored qualification state and gold jobs done (:u, :g)
QUALIFICATION_STATE = ("SELECT qualification, (SELECT COUNT(*) FROM submissions s JOIN items i ON i.id = s.item_id "
                       "WHERE s.user_id = :u AND i.split = :g) FROM users WHERE id = :u")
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
    """What :func:`lease_next` leased (None: nothing left), and the candidates ranked after it.

    ``after`` is None when those are unknown (a renewed or gold lease, or a candidate list cut at its limit).
    A new lease from the candidates also knows, read with them, how many objects its image has and the
    annotator's :func:`progress` (None: a renewed or gold lease).
    """

    item: Item | None
    after: list[Item] | None
    objects: int | None = None
    progress: dict | None = None


def lease_next(conn: Connection, user_id: int, now: float, k: int, lease_seconds: float) -> Lease:
    """Lease the next (task, image) for this annotator inside ``conn``'s write transaction (see :class:`Lease`).

    An annotator keeps one lease at a time: asking again returns the same item with a renewed
    lease. New leases go to the unfinished items nearest completion (done + leased, below K) that
    the annotator has not done. Expired leases are swept first (in the renewal's round trip).
    """
    params = {"now": now, "e": now + lease_seconds, "u": user_id}
    renewed = chained(conn, [SWEEP_EXPIRED], RENEW, params, columns=1)  # disjoint rows: expired and live leases
    try:  # gold first: qualification's, or due at the gold rate
        item_id = renewed[0][0] if renewed else claim_first_job(conn, user_id, now, lease_seconds)
    except HeldOut:
        return Lease(None, [])
    if item_id is None:
        return _claim(conn, user_id, now, k, lease_seconds)
    task, image_id = first(conn, "SELECT task, image_id FROM items WHERE id = :i", {"i": item_id}, columns=2)
    return Lease(Item(item_id, task, image_id), None)

def _claim(conn: Connection, user_id: int, now: float, k: int, lease_seconds: float) -> Lease:
    """Lease the best candidate item (see :func:`_candidates`) that still has room under its lock.

    On PostgreSQL, a candidate locked by another transaction is passed over for the next one;
    only when every open item was passed over does the claim wait briefly and look again.
    Candidates found full under their lock are dropped. (SQLite's write transaction is exclusive:
    its first candidate always has room.)
    """
    params = {"u": user_id, "e": now + lease_seconds, "now": now, "k": k}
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
            if not rows(conn, LEASE_IF_ROOM, {**params, "i": item.id}, columns=1):
                continue
            after = candidates[n + 1 :]  # its first is the foreseen next job, unless the list was cut just here
            return Lease(item, after if after or len(found) < limit else None, objects[item.id], known)

def item_of(engine: Engine, user: User, task: int, image_id: int) -> Item | None:
    """The item of (task, image) if it is this user's (leased or done) or the user is an admin."""
    with read_tx(engine) as conn:
        item_id = scalar(conn, "SELECT id FROM items WHERE task = :t AND image_id = :i", {"t": task, "i": image_id})
        if item_id is None or not (user.is_admin or _is_theirs(conn, user.id, item_id)):
            return None
    return Item(item_id, task, image_id)

def may_see_image(engine: Engine, user: User, image_id: int, k: int) -> bool:
    """Whether the user may load this image: an admin, one of their leased or done items shows it, or
    it is the picture of the item :func:`peek` foresees after their lease (to preload it)."""
    if user.is_admin:
        return True
    with read_tx(engine) as conn:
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
        foreseen = None if lease is None else peek(conn, user.id, k, lease)
    return foreseen is not None and foreseen.image_id == image_id

def image_path(engine: Engine, image_id: int) -> Path | None:
    """Where the image file of ``image_id`` lies."""
    with read_tx(engine) as conn:
        path = scalar(conn, "SELECT path FROM images WHERE id = :i", {"i": image_id})
    return None if path is None else Path(path)

def progress_of(engine: Engine, user_id: int, k: int) -> dict:
    """This annotator's count of finished jobs and of items still open to them."""
    with read_tx(engine) as conn:
        return progress(conn, user_id, k)

class HeldOut(Exception):
    """No job for this annotator now: not qualified, or qualifying without a gold item left to them."""


def claim_first_job(conn: Connection, user_id: int, now: float, lease_seconds: float) -> int | None:
    """The gold item to lease before any live job (qualification's, then one due at the gold rate), or None: a
    live job next. Raises :class:`HeldOut` when the annotator gets no job at all.

    Without qualification this is :func:`claim_gold`; with it, one statement more.
    """
    rule = qualification_rule(conn)
    if rule is not None:
        state, gold_done = first(conn, QUALIFICATION_STATE, {"u": user_id, "g": GOLD}, columns=2)
        if state is None and next_job_is_gold(gold_done, rule):
            item_id = lease_gold(conn, user_id, now, lease_seconds)
            if item_id is not None:
                return item_id
        if state is None:  # N gold jobs done before the rule, or no gold item left: decide now if one can
            state = settle_qualification(conn, user_id)
        if state not in (QUALIFIED, ADMITTED):
            raise HeldOut
    return claim_gold(conn, user_id, now, lease_seconds)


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


PROGRESS_COLUMNS = (  # the columns of progress(), for statements that read more beside them (:u, :k)
    "(SELECT COUNT(*) FROM submissions WHERE user_id = :u) AS done, "
    f"(SELECT value FROM counters WHERE name = '{OPEN_ITEMS}') - "
    "(SELECT COUNT(*) FROM submissions s JOIN items i ON i.id = s.item_id "
    f"WHERE s.user_id = :u AND {open_item_filter('i')}) AS remaining"
)


def progress(conn: Connection, user_id: int, k: int) -> dict:
    """``{"done", "remaining"}``: the annotator's finished jobs and the unfinished items they have not done.

    The campaign's open items are a stored count (see :func:`~cocotasks.annotate.schema.recount_open_items`),
    not a scan of every item.
    """
    done, remaining = first(conn, f"SELECT {PROGRESS_COLUMNS}", {"k": k, "u": user_id}, columns=2)
    return {"done": done, "remaining": remaining}


def _candidates(conn: Connection, user_id: int, k: int, limit: int) -> tuple[list[Item], dict[int, int], dict | None]:
    """Items open to this user, the most loaded (done + leased, below K) first, then by id; per item id, how many
    objects its image has; and the user's :func:`progress` (None when no item is open to them).

    Two index-friendly parts of one statement instead of a scan of every item: the few started items
    (some votes or a lease) ranked by load; then untouched items, all at load 0, in id order. The open
    started items are a range of ``ix_items_started`` (finished ones lie above it) and the leased ones are
    looked up by id, so the cost grows neither with the campaign nor with its finished part.
    """
    statement = CANDIDATES_POSTGRES if is_postgres(conn.engine) else CANDIDATES
    found = rows(conn, statement, {"k": k, "u": user_id, "limit": limit}, columns=6)
    known = {"done": found[0].done, "remaining": found[0].remaining} if found else None
    return [Item(*row[:3]) for row in found], {row.id: row.objects for row in found}, known


# the leased campaign items (id, task, image_id, done_count, extra); on PostgreSQL each looked up by its id (the
# OFFSET 0 keeps the lateral subquery a subquery): with the counts of an empty leases table the planner would
# otherwise hash-join the leases with every item (20 ms a lease at 50,400 items, until autovacuum counts them)
LEASED = ("SELECT i.id, i.task, i.image_id, i.done_count, i.extra FROM leases l JOIN items i ON i.id = l.item_id "
          f"WHERE {not_gold('i')}")
LEASED_POSTGRES = ("SELECT i.* FROM leases l CROSS JOIN LATERAL (SELECT i.id, i.task, i.image_id, i.done_count, "
                   f"i.extra FROM items i WHERE i.id = l.item_id AND {not_gold('i')} OFFSET 0) i")


def _candidates_statement(leased: str) -> str:
    """(id, task, image_id, objects, done, remaining) of the items open to :u, best first (:k, :limit); ``leased``:
    the statement of the leased items."""
    return (
        "SELECT id, task, image_id, "
        "(SELECT COUNT(*) FROM objects o WHERE o.image_id = candidates.image_id) AS objects, "
        f"{PROGRESS_COLUMNS} FROM ("
        "SELECT * FROM (SELECT 0 AS part, occupied, id, task, image_id FROM ("
        "SELECT s.done_count + (SELECT COUNT(*) FROM leases l WHERE l.item_id = s.id) AS occupied, s.* FROM ("
        "SELECT i.id, i.task, i.image_id, i.done_count, i.extra FROM items i "
        f"WHERE i.done_count > 0 AND {open_item_filter('i')} "
        f"UNION {leased}) s) started "
        "WHERE occupied < :k + extra "
        "AND NOT EXISTS (SELECT 1 FROM submissions s WHERE s.item_id = started.id AND s.user_id = :u) "
        "ORDER BY occupied DESC, id LIMIT :limit) started "
        "UNION ALL SELECT * FROM (SELECT 1 AS part, 0 AS occupied, i.id, i.task, i.image_id FROM items i "
        f"WHERE i.done_count = 0 AND {not_gold('i')} AND NOT EXISTS (SELECT 1 FROM leases l WHERE l.item_id = i.id) "
        "ORDER BY i.id LIMIT :limit) untouched"
        ") candidates ORDER BY part, occupied DESC, id LIMIT :limit"
    )


CANDIDATES = _candidates_statement(LEASED)
CANDIDATES_POSTGRES = _candidates_statement(LEASED_POSTGRES)


def peek(conn: Connection, user_id: int, k: int, current: int) -> Item | None:
    """The item :func:`lease_next` would most likely lease this annotator after ``current``; takes no lease.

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
