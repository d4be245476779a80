"""Submissions: an annotator's choice for an item, checked and recorded in one transaction, and read back."""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence

import orjson
from sqlalchemy import Connection, Engine
from sqlalchemy.exc import IntegrityError

from cocotasks.annotate.db import (
    begin_write,
    chained,
    first,
    is_id,
    is_postgres,
    lock_item,
    read_tx,
    rows,
    run,
    sql,
    write_tx,
)
from cocotasks.annotate.import_cache import ImportedRows
from cocotasks.annotate.open_items import add_open_items
from cocotasks.annotate.qualification import settle_qualification
from cocotasks.annotate.redundancy import extend_if_unsettled
from cocotasks.annotate.schema import GOLD

# a new vote (:i item, :u user, :s selected, :n none suitable, :t time): its row, the voter's lease (if any)
# released, the item's count raised (returning what adaptive redundancy needs); disjoint tables, so one round
# trip on PostgreSQL (see db.chained)
ADD_VOTE = (
    "INSERT INTO submissions (item_id, user_id, selected, none_suitable, created_at, updated_at) "
    "VALUES (:i, :u, :s, :n, :t, :t)"
)
RELEASE_LEASE = "DELETE FROM leases WHERE item_id = :i AND user_id = :u"
COUNT_VOTE = "UPDATE items SET done_count = done_count + 1 WHERE id = :i RETURNING done_count, extra, split"
# what _record decides on (:i item, :u user, :now): the item's counts and split, the user's submission, and the
# live leases on it of this user (mine) and of others
SUBMISSION_STATE = (
    "SELECT i.done_count, i.extra, i.split, s.id AS submission, s.selected, s.none_suitable, "
    "(SELECT COUNT(*) FROM leases l WHERE l.item_id = i.id AND l.user_id = :u AND l.expires_at > :now) AS mine, "
    "(SELECT COUNT(*) FROM leases l WHERE l.item_id = i.id AND l.user_id <> :u AND l.expires_at > :now) AS others "
    "FROM items i LEFT JOIN submissions s ON s.item_id = i.id AND s.user_id = :u WHERE i.id = :i"
)


class SubmitError(Exception):
    """A submission refused; ``status`` is the HTTP status the web app answers with."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


class Submissions:
    """Recording and reading choices (a part of :class:`~cocotasks.annotate.store.Store`)."""

    engine: Engine
    annotators_per_item: int
    imported: ImportedRows

    def submit(
        self,
        user_id: int,
        task: int,
        image_id: int,
        selected: Sequence[int],
        none_suitable: bool,
        now: float | None = None,
    ) -> dict:
        """Record (or replace) this annotator's choice for (task, image) in one transaction.

        A first choice needs the annotator's live lease on the item (see :meth:`lease_next`); a later one
        edits their own earlier choice. Returns ``{"task", "image_id", "selected", "none"}``, the same
        for a repeated identical submission. Raises :class:`SubmitError` (400 bad choice, 404 no such
        item, 409 not leased to this annotator).
        """
        with self.engine.connect() as conn:
            return self.submit_in(conn, user_id, task, image_id, selected, none_suitable, now)

    def submit_in(
        self,
        conn: Connection,
        user_id: int,
        task: int,
        image_id: int,
        selected: Sequence[int],
        none_suitable: bool,
        now: float | None = None,
    ) -> dict:
        """:meth:`submit` on ``conn``, in its write transaction (a writing request's, see
        :func:`cocotasks.annotate.context.writes`) or, when it has none, in one of its own; commits it."""
        chosen = check_choice(selected, none_suitable)
        now = time.time() if now is None else now
        item_id = self.imported.known_item(task, image_id, chosen)
        if item_id is None and not conn.in_transaction():
            with conn.begin():  # items and objects never change (objects may be added): checked outside the lock
                item_id = self._checked_item(conn, task, image_id, chosen)
        if not conn.in_transaction():
            begin_write(conn)
        if item_id is None:
            item_id = self._checked_item(conn, task, image_id, chosen)
        for retry in (False, True):
            try:
                self._record(conn, user_id, item_id, task, image_id, chosen, none_suitable, now, leased=True)
                conn.commit()
                break
            except IntegrityError:  # a concurrent twin of this very submission won the race: compare with it
                conn.rollback()
                if retry:
                    raise
                begin_write(conn)
        return {"task": task, "image_id": image_id, "selected": chosen, "none": none_suitable}

    def submit_many(
        self, user_id: int, choices: Iterable[tuple[int, int, Sequence[int]]], now: float | None = None
    ) -> int:
        """Submit many (task, image, selected) choices of one annotator in one transaction (empty: none suitable).

        For simulations and bulk loads from Python (the web app has no such route): no lease is needed,
        but the other checks of :meth:`submit` apply to every choice, K included; one bad choice writes
        nothing.
        """
        now = time.time() if now is None else now
        count = 0
        with write_tx(self.engine) as conn:
            item_ids = {(t, i): n for n, t, i in conn.execute(sql("SELECT id, task, image_id FROM items"))}
            selectable: dict[int, set[int]] = {}
            for ann_id, image_id in conn.execute(sql("SELECT id, image_id FROM objects WHERE iscrowd = 0")):
                selectable.setdefault(image_id, set()).add(ann_id)
            for task, image_id, selected in choices:
                chosen = check_choice(list(selected), not selected)
                item_id = item_ids.get((task, image_id))
                if item_id is None:
                    raise SubmitError(404, f"no item for task {task} and image {image_id}")
                _check_objects(chosen, selectable.get(image_id, set()), image_id)
                self._record(conn, user_id, item_id, task, image_id, chosen, not chosen, now, leased=False)
                count += 1
        return count

    def _record(
        self,
        conn: Connection,
        user_id: int,
        item_id: int,
        task: int,
        image_id: int,
        chosen: list[int],
        none_suitable: bool,
        now: float,
        leased: bool,
    ) -> None:
        """Insert, replace or confirm the submission, under the item's lock; K is never exceeded.

        ``leased``: a first submission needs this user's live lease on the item. Then, on PostgreSQL,
        the lock and the read are one ``SELECT ... FOR UPDATE``: its snapshot may predate what the lock's
        previous holder committed, but the item's own row is read as locked (its latest version) and the
        rest does not matter here: other users' leases do not (this user's lease holds the place), and a
        concurrent twin of this submission that committed unseen makes the insert fail on the unique
        (user, item) key, which :meth:`submit` answers by trying again. Without a lease (``submit_many``)
        other users' leases count, so they are read after the lock, in a fresh snapshot.
        """
        params = {"i": item_id, "u": user_id, "now": now}
        if leased and is_postgres(conn.engine):
            state = first(conn, SUBMISSION_STATE + " FOR UPDATE OF i", params)
        else:
            lock_item(conn, item_id, skip_locked=False)
            state = first(conn, SUBMISSION_STATE, params)
        done_count, extra, split, submission, stored, stored_none, mine, others = state
        encoded = orjson.dumps(chosen).decode()
        if submission is not None:
            if stored != encoded or bool(stored_none) != none_suitable:
                run(
                    conn,
                    "UPDATE submissions SET selected = :s, none_suitable = :n, updated_at = :t WHERE id = :id",
                    {"s": encoded, "n": int(none_suitable), "t": now, "id": submission},
                )
            return
        if leased and not mine:
            raise SubmitError(409, f"task {task} image {image_id} is not leased to you (or its lease ran out)")
        k = self.annotators_per_item
        if not mine and (split == GOLD or done_count + others >= k + extra):
            raise SubmitError(409, f"task {task} image {image_id} already has its {k + extra} annotators")
        vote = {"i": item_id, "u": user_id, "s": encoded, "n": int(none_suitable), "t": now}
        counted = chained(conn, [ADD_VOTE, RELEASE_LEASE], COUNT_VOTE, vote)[0]
        if counted[2] == GOLD:  # perhaps the last of a qualification's gold jobs
            settle_qualification(conn, user_id)
        full = counted[2] != GOLD and counted[0] == k + counted[1]  # this vote closed the item
        reopened = extend_if_unsettled(conn, item_id, k, counted) and full  # (an over-full one stays closed)
        add_open_items(conn, int(reopened) - int(full))

    def _checked_item(self, conn: Connection, task: int, image_id: int, chosen: list[int]) -> int:
        """The item of (task, image), after checking that every chosen id is a selectable object of its image."""
        found = rows(
            conn,
            "SELECT i.id, o.id AS object FROM items i LEFT JOIN objects o ON o.image_id = i.image_id "
            "AND o.iscrowd = 0 WHERE i.task = :t AND i.image_id = :i",
            {"t": task, "i": image_id},
        )
        if not found:
            raise SubmitError(404, f"no item for task {task} and image {image_id}")
        selectable = frozenset(ann_id for _, ann_id in found if ann_id is not None)
        self.imported.remember_item(task, image_id, found[0][0], selectable)
        _check_objects(chosen, selectable, image_id)
        return found[0][0]

    def my_submissions(self, user_id: int) -> list[dict]:
        """This annotator's finished jobs, newest first (their own choices only)."""
        with read_tx(self.engine) as conn:
            rows = conn.execute(
                sql(
                    "SELECT i.task, i.image_id, t.name, s.selected, s.none_suitable, s.updated_at FROM submissions s "
                    "JOIN items i ON i.id = s.item_id JOIN tasks t ON t.number = i.task "
                    "WHERE s.user_id = :u ORDER BY s.updated_at DESC, s.id DESC"
                ),
                {"u": user_id},
            )
            return [
                {
                    "task": r.task,
                    "task_name": r.name,
                    "image_id": r.image_id,
                    "selected": orjson.loads(r.selected),
                    "none": bool(r.none_suitable),
                    "updated_at": r.updated_at,
                }
                for r in rows
            ]


def _check_objects(chosen: list[int], selectable: set[int], image_id: int) -> None:
    foreign = [a for a in chosen if a not in selectable]
    if foreign:
        raise SubmitError(400, f"objects {foreign} are not selectable objects of image {image_id}")


def check_choice(selected: object, none_suitable: object) -> list[int]:
    """Check the shape of a choice: a list of integer ids, or an empty list with an explicit "none suitable"."""
    if not isinstance(selected, list | tuple) or not all(is_id(a) for a in selected):
        raise SubmitError(400, "selected must be a list of integer object ids")
    if not isinstance(none_suitable, bool):
        raise SubmitError(400, "none must be true or false")
    chosen = sorted(set(selected))
    if none_suitable and chosen:
        raise SubmitError(400, "'none suitable' cannot come with selected objects")
    if not none_suitable and not chosen:
        raise SubmitError(400, "nothing selected: choose objects or say 'none suitable'")
    return chosen
