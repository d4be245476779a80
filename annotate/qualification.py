"""Qualification before live work in the campaign (``init --qualification N --qualification-pass P``).

A new annotator's first N jobs are gold items, leased before any live one. At the submission that completes
them they are scored (:func:`cocotasks.qualification.qualification`: the share of gold objects answered right
over their first N gold jobs) and the state is stored on their user row: *qualified* (score ≥ P) or *not
qualified*; ``NULL`` while in progress. Whoever is not qualified is held out: ``users.suspended`` =
:data:`~cocotasks.annotate.schema.HELD_OUT`, the one flag that takes votes out of the K count, the export, the
quality table and every aggregation; they log in but get no job. The admin lets anyone in (*admitted*:
``annotate admit NAME`` or the admin page), and their votes count from then on.

A campaign with G < N gold items scores each annotator on all G; with none, qualification cannot start and
annotators in progress get no job until gold items are imported. Turning qualification on in a running
campaign (init again) makes every annotator without a state qualify before their next live job.
"""

from __future__ import annotations

import math

import orjson
from sqlalchemy import Connection, Engine

from cocotasks.annotate.db import first, rows, run, scalar, write_tx
from cocotasks.annotate.gold import claim_gold, gold_answers, lease_gold
from cocotasks.annotate.schema import GOLD, HELD_OUT, current_setting, set_setting
from cocotasks.annotate.suspension import recount_items_of
from cocotasks.io.errors import CocoTasksError
from cocotasks.qualification import ADMITTED, NOT_QUALIFIED, QUALIFIED, QualificationRule, qualification
from cocotasks.vote_table import expand_ballots

DEFAULT_PASS_SCORE = 0.8
LABELS = {QUALIFIED: "qualified", NOT_QUALIFIED: "not qualified", ADMITTED: "let in by admin"}
# the user's stored state and gold jobs done (:u, :g)
STATE = ("SELECT qualification, (SELECT COUNT(*) FROM submissions s JOIN items i ON i.id = s.item_id "
         "WHERE s.user_id = :u AND i.split = :g) FROM users WHERE id = :u")


class HeldOut(Exception):
    """No job for this annotator now: not qualified, or qualifying without a gold item left to them."""


def qualification_rule(conn: Connection) -> QualificationRule | None:
    """The campaign's rule (None: no qualification), from the recent copy of the settings (no statement)."""
    jobs = int(current_setting(conn, "qualification_jobs", "0"))
    pass_score = float(current_setting(conn, "qualification_pass", repr(DEFAULT_PASS_SCORE)))
    return QualificationRule(jobs, pass_score) if jobs else None


def set_qualification(engine: Engine, jobs: int | None, pass_score: float | None) -> QualificationRule | None:
    """Store N (0: off) and P where given (P unset: :data:`DEFAULT_PASS_SCORE`); returns the rule in force."""
    if jobs is not None and jobs < 0:
        raise CocoTasksError(f"--qualification must be 0 (off) or more gold jobs, got {jobs}")
    if pass_score is not None and not 0 <= pass_score <= 1:
        raise CocoTasksError(f"--qualification-pass must be between 0 and 1, got {pass_score}")
    with write_tx(engine) as conn:
        if jobs is not None:
            set_setting(conn, "qualification_jobs", str(jobs))
        if pass_score is not None:
            set_setting(conn, "qualification_pass", repr(pass_score))
        return qualification_rule(conn)


def gold_items(conn: Connection) -> int:
    """How many gold items the campaign has."""
    return scalar(conn, "SELECT COUNT(*) FROM items WHERE split = :g", {"g": GOLD})


def claim_first_job(conn: Connection, user_id: int, now: float, lease_seconds: float) -> int | None:
    """The gold item to lease before any live job (qualification's, then one due at the gold rate), or None: a
    live job next. Raises :class:`HeldOut` when the annotator gets no job at all.

    Without qualification this is :func:`~cocotasks.annotate.gold.claim_gold`; with it, one statement more.
    """
    rule = qualification_rule(conn)
    if rule is not None:
        state, gold_done = first(conn, STATE, {"u": user_id, "g": GOLD})
        if state is None and gold_done < rule.jobs:
            item_id = lease_gold(conn, user_id, now, lease_seconds)
            if item_id is not None:
                return item_id
        if state is None:  # N gold jobs done before the rule, or no gold item left: decide now if one can
            state = settle_qualification(conn, user_id)
        if state not in (QUALIFIED, ADMITTED):
            raise HeldOut
    return claim_gold(conn, user_id, now, lease_seconds)


def settle_qualification(conn: Connection, user_id: int) -> str | None:
    """Score the annotator once they have done their qualification's gold jobs (all of them when the campaign
    has fewer than N), store their state and hold them out when they fail; returns the state (None: in progress,
    or no qualification). A state once stored stays (see :func:`admit`)."""
    rule = qualification_rule(conn)
    if rule is None:
        return None
    state = scalar(conn, "SELECT qualification FROM users WHERE id = :u", {"u": user_id})
    jobs = min(rule.jobs, gold_items(conn))
    if state is not None or jobs == 0:
        return state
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


def admit(engine: Engine, name: str) -> int:
    """Let the user ``name`` in whatever their qualification (``annotate admit``): they get live jobs and their
    votes count; returns how many items' vote counts changed."""
    with write_tx(engine) as conn:
        user_id = scalar(conn, "SELECT id FROM users WHERE name = :n", {"n": name})
        if user_id is None:
            raise CocoTasksError(f"no user named {name!r}")
        run(conn, "UPDATE users SET qualification = :a WHERE id = :u", {"a": ADMITTED, "u": user_id})
        let_in = run(conn, "UPDATE users SET suspended = 0 WHERE id = :u AND suspended = :h",
                     {"h": HELD_OUT, "u": user_id})
        return recount_items_of(conn, user_id) if let_in else 0


def qualification_states(conn: Connection) -> dict[str, tuple[str, float | None]]:
    """Per user name, when the campaign has qualification: (state as shown, score) — ``in progress k/N``
    (k gold jobs done of the N, or of all gold items when fewer), ``qualified``, ``not qualified``,
    ``let in by admin``."""
    rule = qualification_rule(conn)
    if rule is None:
        return {}
    jobs = min(rule.jobs, gold_items(conn)) or rule.jobs
    found = rows(conn, "SELECT u.name, u.qualification, u.qualification_score, (SELECT COUNT(*) FROM submissions s "
                 "JOIN items i ON i.id = s.item_id WHERE s.user_id = u.id AND i.split = :g) FROM users u "
                 "WHERE u.role = 'annotator'", {"g": GOLD})
    return {name: (LABELS[state] if state else f"in progress {min(done, jobs)}/{jobs}", score)
            for name, state, score, done in found}
