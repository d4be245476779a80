"""Adaptive redundancy: an item whose least-agreed object is still unsettled after its votes gets one more annotator.

After K (+ extra) votes, an item that is not settled gets one more annotator, up to M in all
(``init --max-annotators-per-item M``). Settled means, with ``--agreement-target A``, that its least-agreed
object has a majority share of at least A; with ``--stop-confidence C`` (stop when confident,
:mod:`cocotasks.stopping`), that every object's posterior of its most likely label, under the campaign's
annotator model (:mod:`.annotator_model`), is at least C. One of the two at a time.
"""

from __future__ import annotations

import numpy as np
import orjson
from sqlalchemy import Connection, Engine

from cocotasks.annotate.annotator_model import current_model
from cocotasks.annotate.db import run, sql, write_tx
from cocotasks.annotate.schema import GOLD, current_setting, set_setting
from cocotasks.io.errors import CocoTasksError
from cocotasks.stopping import SETTLED, AnnotatorModel, StopRule, confidence, decide, object_log_odds
from cocotasks.vote_table import VoteTable, expand_ballots, least_agreed_share


def redundancy_settings(conn: Connection, k: int) -> tuple[int, float]:
    """(M, A): most annotators an item may get, and the agreement target (0: adaptive redundancy off)."""
    most = current_setting(conn, "max_annotators_per_item", str(k))
    return int(most), float(current_setting(conn, "agreement_target", "0"))


def stop_rule(conn: Connection, k: int) -> StopRule | None:
    """The stop-when-confident rule in force (K, M, C), None when it is off (C = 0)."""
    level = float(current_setting(conn, "stop_confidence", "0"))
    return StopRule(k, redundancy_settings(conn, k)[0], level) if level > 0 else None


def item_votes(conn: Connection, item_id: int) -> VoteTable:
    """The votes on one item, its ballots expanded (:func:`~cocotasks.vote_table.expand_ballots`), suspended
    annotators flagged (:meth:`~cocotasks.vote_table.VoteTable.counted` leaves them out)."""
    found = conn.execute(sql("SELECT i.task, i.image_id, o.id FROM items i JOIN objects o ON o.image_id = i.image_id "
                             "AND o.iscrowd = 0 WHERE i.id = :i ORDER BY o.id"), {"i": item_id}).all()
    task, image_id = found[0][:2] if found else (0, 0)  # (no selectable object: its ballots cast no vote)
    objects = [row[2] for row in found]
    ballots = conn.execute(
        sql("SELECT u.name, s.selected, u.suspended FROM submissions s JOIN users u ON u.id = s.user_id "
            "WHERE s.item_id = :i ORDER BY u.name"), {"i": item_id}).all()
    return expand_ballots([task] * len(ballots), [image_id] * len(ballots), [b.name for b in ballots],
                          [orjson.loads(b.selected) for b in ballots], {image_id: objects},
                          suspended={b.name for b in ballots if b.suspended})


def extend_if_unsettled(conn: Connection, item_id: int, k: int, counted: tuple[int, int, str]) -> bool:
    """After a new vote: give the item one more annotator when it is full but unsettled; whether it did.

    ``counted``: the item's ``(done_count, extra, split)`` after the vote (as its UPDATE returned them).
    """
    done_count, extra, split = counted
    if split == GOLD or done_count < k + extra:
        return False
    most, target = redundancy_settings(conn, k)
    rule = stop_rule(conn, k)
    if k + extra >= most or (target <= 0 and rule is None):
        return False
    votes = item_votes(conn, item_id).counted()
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
        if most is not None:
            set_setting(conn, "max_annotators_per_item", str(most))
        if target is not None:
            set_setting(conn, "agreement_target", repr(target))
        if level is not None:
            set_setting(conn, "stop_confidence", repr(level))
        if redundancy_settings(conn, k)[1] > 0 and stop_rule(conn, k) is not None:
            raise CocoTasksError("--agreement-target and --stop-confidence are two rules for one thing: "
                                 "set the other one to 0")
        return redundancy_settings(conn, k)
