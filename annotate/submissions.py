"""Submissions: an annotator's choice for an item, checked and recorded in one transaction, and read back;
what a new vote changes besides its row: the stored count of open items, adaptive redundancy and, the last of a
qualification's gold jobs, the annotator's qualification (scored here, :func:`settle_qualification`; see
:mod:`.queue`); the recount of an annotator's items when their votes begin or cease to count.

Adaptive redundancy: after K (+ extra) votes, an item that is not settled gets one more annotator, up to M in
all (``init --max-annotators-per-item M``). Settled means, with ``--agreement-target A``, that its least-agreed
object has a majority share of at least A; with ``--stop-confidence C`` (stop when confident,
:mod:`cocotasks.stopping`), that every object's posterior of its most likely label, under the campaign's
annotator model, is at least C. One of the two at a time.

The stop rule's annotator model is stored by the refit (:mod:`.refit`) and read (from a recent copy) by every
process: one row of ``annotator_models`` per fit, the latest in force (older rows are removed when a new one is
stored); without one the rule uses :data:`~cocotasks.stopping.PRIOR_MODEL`. ``ballots`` is how many
submissions the campaign held when the fitted votes were read (the refit's cheap check).

The open items (campaign items, not gold, below their K + extra votes) are a stored count (see
:func:`~cocotasks.annotate.schema.recount_open_items`) that every write changing it adjusts in its own
transaction: a vote closing an item, redundancy reopening one, a suspension, an import.
"""

from __future__ import annotations

import math
import time
from collections import defaultdict
from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import orjson
from sqlalchemy import Connection, Engine
from sqlalchemy.exc import IntegrityError

from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.db import (
    begin_write,
    chained,
    copies_changed,
    current_setting,
    first,
    is_id,
    is_postgres,
    lock_item,
    qualification_rule,
    read_tx,
    recent_copy,
    rows,
    run,
    scalar,
    set_given,
    sql,
    stored_annotators_per_item,
    write_tx,
)
from cocotasks.annotate.import_cache import ImportedRows
from cocotasks.annotate.schema import GOLD, HELD_OUT, OPEN_ITEM_FILTER, OPEN_ITEMS
from cocotasks.io.errors import CocoTasksError
from cocotasks.qualification import NOT_QUALIFIED, QUALIFIED, QualificationRule, qualification
from cocotasks.stopping import PRIOR_MODEL, SETTLED, AnnotatorModel, StopRule, confidence, decide, object_log_odds
from cocotasks.vote_table import VoteTable, expand_ballots, least_agreed_share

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


def submit(
    campaign: Campaign,
    user_id: int,
    task: int,
    image_id: int,
    selected: Sequence[int],
    none_suitable: bool,
    now: float | None = None,
) -> dict:
    """Record (or replace) this annotator's choice for (task, image) in one transaction.

    A first choice needs the annotator's live lease on the item (see :func:`~cocotasks.annotate.queue.lease_next`);
    a later one edits their own earlier choice. Returns ``{"task", "image_id", "selected", "none"}``, the same
    for a repeated identical submission. Raises :class:`SubmitError` (400 bad choice, 404 no such
    item, 409 not leased to this annotator).
    """
    with campaign.engine.connect() as conn:
        begin_write(conn)
        return submit_in(conn, campaign, user_id, task, image_id, selected, none_suitable, now)


def submit_in(
    conn: Connection,
    campaign: Campaign,
    user_id: int,
    task: int,
    image_id: int,
    selected: Sequence[int],
    none_suitable: bool,
    now: float | None = None,
) -> dict:
    """:func:`submit` in ``conn``'s write transaction (a writing request's, see
    :func:`cocotasks.annotate.request.writes`), which it commits."""
    chosen = check_choice(selected, none_suitable)
    now = time.time() if now is None else now
    item_id, objects = (campaign.imported.known_item(task, image_id, chosen)
                        or _checked_item(conn, campaign.imported, task, image_id, chosen))
    for retry in (False, True):
        try:
            _record(conn, campaign.annotators_per_item, user_id, item_id, (task, image_id, objects), chosen,
                    none_suitable, now, leased=True)
            conn.commit()
            break
        except IntegrityError:  # a concurrent twin of this very submission won the race: compare with it
            conn.rollback()
            if retry:
                raise
            begin_write(conn)
    return {"task": task, "image_id": image_id, "selected": chosen, "none": none_suitable}


def submit_many(
    campaign: Campaign, user_id: int, choices: Iterable[tuple[int, int, Sequence[int]]], now: float | None = None
) -> int:
    """Submit many (task, image, selected) choices of one annotator in one transaction (empty: none suitable).

    For simulations and bulk loads from Python (the web app has no such route): no lease is needed,
    but the other checks of :func:`submit` apply to every choice, K included; one bad choice writes
    nothing.
    """
    now = time.time() if now is None else now
    count = 0
    with write_tx(campaign.engine) as conn:
        item_ids = {(t, i): n for n, t, i in conn.execute(sql("SELECT id, task, image_id FROM items"))}
        selectable: dict[int, set[int]] = {}
        for ann_id, image_id in conn.execute(sql("SELECT id, image_id FROM objects WHERE iscrowd = 0")):
            selectable.setdefault(image_id, set()).add(ann_id)
        for task, image_id, selected in choices:
            chosen = check_choice(list(selected), not selected)
            item_id = item_ids.get((task, image_id))
            if item_id is None:
                raise SubmitError(404, f"no item for task {task} and image {image_id}")
            objects = selectable.get(image_id, set())
            _check_objects(chosen, objects, image_id)
            _record(conn, campaign.annotators_per_item, user_id, item_id, (task, image_id, objects), chosen,
                    not chosen, now, leased=False)
            count += 1
    return count

def _record(
    conn: Connection,
    k: int,
    user_id: int,
    item_id: int,
    image: tuple[int, int, Collection[int]],
    chosen: list[int],
    none_suitable: bool,
    now: float,
    leased: bool,
) -> None:
    """Insert, replace or confirm the submission, under the item's lock; K is never exceeded.

    ``image``: the item's task, image id and the image's selectable object ids.

    ``leased``: a first submission needs this user's live lease on the item. Then, on PostgreSQL,
    the lock and the read are one ``SELECT ... FOR UPDATE``: its snapshot may predate what the lock's
    previous holder committed, but the item's own row is read as locked (its latest version) and the
    rest does not matter here: other users' leases do not (this user's lease holds the place), and a
    concurrent twin of this submission that committed unseen makes the insert fail on the unique
    (user, item) key, which :func:`submit_in` answers by trying again. Without a lease (``submit_many``)
    other users' leases count, so they are read after the lock, in a fresh snapshot.
    """
    task, image_id = image[:2]
    params = {"i": item_id, "u": user_id, "now": now}
    if leased and is_postgres(conn.engine):
        state = first(conn, SUBMISSION_STATE + " FOR UPDATE OF i", params, columns=8)
    else:
        lock_item(conn, item_id, skip_locked=False)
        state = first(conn, SUBMISSION_STATE, params, columns=8)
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
    if not mine and (split == GOLD or done_count + others >= k + extra):
        raise SubmitError(409, f"task {task} image {image_id} already has its {k + extra} annotators")
    vote = {"i": item_id, "u": user_id, "s": encoded, "n": int(none_suitable), "t": now}
    counted = chained(conn, [ADD_VOTE, RELEASE_LEASE], COUNT_VOTE, vote, columns=3)[0]
    if counted[2] == GOLD:  # perhaps the last of a qualification's gold jobs
        settle_qualification(conn, user_id)
    full = counted[2] != GOLD and counted[0] == k + counted[1]  # this vote closed the item
    reopened = extend_if_unsettled(conn, item_id, image, k, counted) and full  # (an over-full one stays closed)
    add_open_items(conn, int(reopened) - int(full))


def _checked_item(conn: Connection, imported: ImportedRows, task: int, image_id: int,
                  chosen: list[int]) -> tuple[int, frozenset[int]]:
    """The item of (task, image) and its image's selectable ids, after checking that every chosen id is one."""
    found = rows(
        conn,
        "SELECT i.id, o.id AS object FROM items i LEFT JOIN objects o ON o.image_id = i.image_id "
        "AND o.iscrowd = 0 WHERE i.task = :t AND i.image_id = :i",
        {"t": task, "i": image_id},
    )
    if not found:
        raise SubmitError(404, f"no item for task {task} and image {image_id}")
    selectable = frozenset(ann_id for _, ann_id in found if ann_id is not None)
    imported.remember_item(task, image_id, found[0][0], selectable)
    _check_objects(chosen, selectable, image_id)
    return found[0][0], selectable

def my_submissions(engine: Engine, user_id: int) -> list[dict]:
    """This annotator's finished jobs, newest first (their own choices only)."""
    with read_tx(engine) as conn:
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


def add_open_items(conn: Connection, delta: int) -> None:
    """Add ``delta`` (negative: closed items) to the stored count of open items."""
    if delta:
        run(conn, "UPDATE counters SET value = value + :d WHERE name = :n", {"d": delta, "n": OPEN_ITEMS})


def redundancy_settings(conn: Connection, k: int) -> tuple[int, float]:
    """(M, A): most annotators an item may get, and the agreement target (0: adaptive redundancy off)."""
    most = current_setting(conn, "max_annotators_per_item", str(k))
    return int(most), float(current_setting(conn, "agreement_target", "0"))


def stop_rule(conn: Connection, k: int) -> StopRule | None:
    """The stop-when-confident rule in force (K, M, C), None when it is off (C = 0)."""
    level = float(current_setting(conn, "stop_confidence", "0"))
    return StopRule(k, redundancy_settings(conn, k)[0], level) if level > 0 else None


def item_votes(conn: Connection, item_id: int, image: tuple[int, int, Collection[int]]) -> VoteTable:
    """The votes on one item (``image``: its task, image id and selectable object ids), its ballots expanded
    (:func:`~cocotasks.vote_table.expand_ballots`), suspended annotators flagged
    (:meth:`~cocotasks.vote_table.VoteTable.counted` leaves them out)."""
    task, image_id, selectable = image
    objects = sorted(selectable)
    ballots = conn.execute(
        sql("SELECT u.name, s.selected, u.suspended FROM submissions s JOIN users u ON u.id = s.user_id "
            "WHERE s.item_id = :i ORDER BY u.name"), {"i": item_id}).all()
    return expand_ballots([task] * len(ballots), [image_id] * len(ballots), [b.name for b in ballots],
                          [orjson.loads(b.selected) for b in ballots], {image_id: objects},
                          suspended={b.name for b in ballots if b.suspended})


def extend_if_unsettled(conn: Connection, item_id: int, image: tuple[int, int, Collection[int]], k: int,
                        counted: tuple[int, int, str]) -> bool:
    """After a new vote: give the item (of ``image``, see :func:`item_votes`) one more annotator when it is full but
    unsettled; whether it did.

    ``counted``: the item's ``(done_count, extra, split)`` after the vote (as its UPDATE returned them).
    """
    done_count, extra, split = counted
    if split == GOLD or done_count < k + extra:
        return False
    most, target = redundancy_settings(conn, k)
    rule = stop_rule(conn, k)
    if k + extra >= most or (target <= 0 and rule is None):
        return False
    votes = item_votes(conn, item_id, image).counted()
    if rule is not None and settled(votes, done_count, current_model(conn), rule):
        return False
    if rule is None and least_agreed_share(votes) >= target:
        return False
    run(conn, "UPDATE items SET extra = extra + 1 WHERE id = :i", {"i": item_id})
    return True


def settled(votes: VoteTable, annotators: int, model: AnnotatorModel, rule: StopRule) -> bool:
    """Whether one item, its counted ``votes`` by ``annotators`` annotators, is settled under ``model``."""
    least = confidence(object_log_odds(votes, model)).min() if votes.n_items else 1.0
    return bool(decide(np.array([annotators]), np.array([least]), rule)[0] == SETTLED)


def set_redundancy(engine: Engine, k: int, most: int | None, target: float | None,
                   level: float | None = None) -> tuple[int, float]:
    """Store M, A and C where given (checked: K <= M, 0 <= A <= 1, C 0 (off) or in (0.5, 1], not both A and C);
    returns (M, A) now in force (C: :func:`stop_rule`)."""
    if most is not None and most < k:
        raise CocoTasksError(f"--max-annotators-per-item must be at least K ({k}), got {most}")
    if target is not None and not 0 <= target <= 1:
        raise CocoTasksError(f"--agreement-target must be between 0 and 1, got {target}")
    if level is not None and level != 0 and not 0.5 < level <= 1:
        raise CocoTasksError(f"--stop-confidence must be 0 (off) or between 0.5 and 1, got {level}")
    with write_tx(engine) as conn:
        set_given(conn, max_annotators_per_item=most, agreement_target=target, stop_confidence=level)
        if redundancy_settings(conn, k)[1] > 0 and stop_rule(conn, k) is not None:
            raise CocoTasksError("--agreement-target and --stop-confidence are two rules for one thing: "
                                 "set the other one to 0")
        return redundancy_settings(conn, k)


def campaign_votes(conn: Connection) -> dict[str, VoteTable]:
    """Every stored vote, one :class:`~cocotasks.vote_table.VoteTable` per split (``train``, ``test``, ``gold``).

    Each submission's ballot is expanded once (:func:`~cocotasks.vote_table.expand_ballots`: 1 on each chosen,
    0 on each other selectable object of its image); votes on gold items and suspended annotators are flagged,
    and :meth:`~cocotasks.vote_table.VoteTable.counted` leaves them out. Rows in split, task, list and
    annotator order (the order of the votes files).
    """
    selectable: dict[int, list[int]] = defaultdict(list)
    for ann_id, image_id in conn.execute(sql("SELECT id, image_id FROM objects WHERE iscrowd = 0 ORDER BY id")):
        selectable[image_id].append(ann_id)
    suspended = set(conn.execute(sql("SELECT name FROM users WHERE suspended <> 0")).scalars())
    by_split: dict[str, list[tuple]] = defaultdict(list)
    for split, *row in conn.execute(sql(
        "SELECT i.split, i.task, i.image_id, u.name, s.selected FROM submissions s "
        "JOIN items i ON i.id = s.item_id JOIN users u ON u.id = s.user_id ORDER BY i.split, i.task, i.position, u.name"
    )):
        by_split[split].append(row)
    return {split: expand_ballots([r[0] for r in rows], [r[1] for r in rows], [r[2] for r in rows],
                                  [orjson.loads(r[3]) for r in rows], selectable, [split == GOLD] * len(rows),
                                  suspended)
            for split, rows in by_split.items()}


NO_VOTES = expand_ballots([], [], [], [], {})


def campaign_table(tables: dict[str, VoteTable]) -> VoteTable:
    """The votes of the campaign's splits (of :func:`campaign_votes`) in one table, gold items' left out."""
    return VoteTable.concat([tables[split] for split in sorted(tables) if split != GOLD] or [NO_VOTES])


@dataclass(frozen=True)
class StoredModel:
    """A model as stored: the model, the submissions there were when its votes were read, its row id."""

    model: AnnotatorModel
    ballots: int
    id: int


PRIOR = StoredModel(PRIOR_MODEL, 0, 0)


def encode(model: AnnotatorModel) -> str:
    """The model as JSON text."""
    return orjson.dumps({"names": model.names, "errors": model.errors.tolist(), "prior": model.prior.tolist(),
                         "pooled": model.pooled.tolist(), "votes": model.votes}).decode()


def decode(text: str) -> AnnotatorModel:
    """The model of :func:`encode`'s text."""
    data = orjson.loads(text)
    return AnnotatorModel(tuple(data["names"]), np.array(data["errors"], dtype=np.float64).reshape(-1, 2, 2),
                          np.array(data["prior"]), np.array(data["pooled"]), int(data["votes"]))


def stored_model(conn: Connection) -> StoredModel:
    """The model in force (:data:`PRIOR` before the first fit), read afresh."""
    row = first(conn, "SELECT id, ballots, model FROM annotator_models ORDER BY id DESC LIMIT 1")
    return PRIOR if row is None else StoredModel(decode(row.model), row.ballots, row.id)


def current_model(conn: Connection) -> AnnotatorModel:
    """The model in force, from this process's recent copy (:func:`~cocotasks.annotate.db.recent_copy`: the hot
    path reads no model per request, and a refit in another process applies within its age)."""
    return recent_copy(conn, "annotator model", stored_model).model


def save_model(conn: Connection, model: AnnotatorModel, ballots: int) -> None:
    """Store ``model`` (fitted on the votes of ``ballots`` submissions) as the one in force; this process's
    :func:`current_model` sees it at once."""
    run(conn, "DELETE FROM annotator_models")
    run(conn, "INSERT INTO annotator_models (votes, ballots, fitted_at, model) VALUES (:v, :b, :t, :m)",
        {"v": model.votes, "b": ballots, "t": time.time(), "m": encode(model)})
    copies_changed()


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
    k = stored_annotators_per_item(conn)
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
    """How many of the items the user voted on are open (see :func:`~cocotasks.annotate.schema.recount_open_items`)."""
    return scalar(conn, f"SELECT COUNT(*) FROM items WHERE {OPEN_ITEM_FILTER} "
                  "AND id IN (SELECT item_id FROM submissions WHERE user_id = :u)", {"k": k, "u": user_id})


def gold_items(conn: Connection) -> int:
    """How many gold items the campaign has."""
    return scalar(conn, "SELECT COUNT(*) FROM items WHERE split = :g", {"g": GOLD})


def gold_answers(conn: Connection) -> dict[tuple[int, int, int], int]:
    """The gold items' known answers: ``{(task, image_id, ann_id): 0|1}``."""
    return {(t, i, a): label for t, i, a, label in conn.execute(
        sql("SELECT i.task, i.image_id, g.ann_id, g.label FROM gold_answers g JOIN items i ON i.id = g.item_id"))}


def settle_qualification(conn: Connection, user_id: int) -> str | None:
    """Score the annotator once they have done their qualification's gold jobs (all of them when the campaign
    has fewer than N), store their state and hold them out when they fail; returns the state (None: in progress,
    or no qualification). A state once stored stays (see :func:`~cocotasks.annotate.qualification.admit`)."""
    rule = qualification_rule(conn)
    if rule is None:
        return None
    state = scalar(conn, "SELECT qualification FROM users WHERE id = :u", {"u": user_id})
    if state is not None:  # (a qualified annotator's later gold votes: no count of the gold items)
        return state
    jobs = min(rule.jobs, gold_items(conn))
    if jobs == 0:
        return None
    ballots = rows(conn, "SELECT i.task, i.image_id, s.selected FROM submissions s JOIN items i ON i.id = s.item_id "
                   "WHERE s.user_id = :u AND i.split = :g ORDER BY s.id", {"u": user_id, "g": GOLD})
    if len(ballots) < jobs:
        return None
    objects: dict[int, list[int]] = {}
    for ann_id, image_id in rows(conn, "SELECT o.id, o.image_id FROM objects o WHERE o.iscrowd = 0 AND o.image_id IN "
                                 "(SELECT image_id FROM items WHERE split = :g) ORDER BY o.id", {"g": GOLD}):
        objects.setdefault(image_id, []).append(ann_id)
    table = expand_ballots([b.task for b in ballots], [b.image_id for b in ballots], ["me"] * len(ballots),
                           [orjson.loads(b.selected) for b in ballots], objects, [True] * len(ballots))
    score = float(qualification(table, gold_answers(conn), QualificationRule(jobs, rule.pass_score)).score.iloc[0])
    state = QUALIFIED if score >= rule.pass_score else NOT_QUALIFIED  # no known answer at all (NaN): not qualified
    run(conn, "UPDATE users SET qualification = :q, qualification_score = :s WHERE id = :u",
        {"q": state, "s": None if math.isnan(score) else score, "u": user_id})
    if state == NOT_QUALIFIED:
        run(conn, "UPDATE users SET suspended = :h WHERE id = :u AND suspended = 0", {"h": HELD_OUT, "u": user_id})
        recount_items_of(conn, user_id)
    return state
