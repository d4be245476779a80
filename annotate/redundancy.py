"""Adaptive redundancy: an item whose least-agreed object is still unsettled after its votes gets one more annotator.

After K (+ extra) votes, an item whose least-agreed object has a majority share below the agreement
target A gets one more annotator, up to M in all (``init --max-annotators-per-item M --agreement-target A``).
"""

from __future__ import annotations

import orjson
from sqlalchemy import Connection, Engine

from cocotasks.annotate.db import run, sql, write_tx
from cocotasks.annotate.schema import GOLD, current_setting, set_setting
from cocotasks.io.errors import CocoTasksError
from cocotasks.vote_table import VoteTable, expand_ballots, least_agreed_share


def redundancy_settings(conn: Connection, k: int) -> tuple[int, float]:
    """(M, A): most annotators an item may get, and the agreement target (0: adaptive redundancy off)."""
    most = current_setting(conn, "max_annotators_per_item", str(k))
    return int(most), float(current_setting(conn, "agreement_target", "0"))


def item_votes(conn: Connection, item_id: int) -> VoteTable:
    """The votes on one item, its ballots expanded (:func:`~cocotasks.vote_table.expand_ballots`), suspended
    annotators flagged (:meth:`~cocotasks.vote_table.VoteTable.counted` leaves them out)."""
    task, image_id = conn.execute(sql("SELECT task, image_id FROM items WHERE id = :i"), {"i": item_id}).one()
    objects = conn.execute(
        sql("SELECT id FROM objects WHERE image_id = :i AND iscrowd = 0 ORDER BY id"), {"i": image_id}).scalars().all()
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
    if k + extra >= most or target <= 0 or least_agreed_share(item_votes(conn, item_id).counted()) >= target:
        return False
    run(conn, "UPDATE items SET extra = extra + 1 WHERE id = :i", {"i": item_id})
    return True


def set_redundancy(engine: Engine, k: int, most: int | None, target: float | None) -> tuple[int, float]:
    """Store M and A where given (checked: K <= M, 0 <= A <= 1); returns the settings now in force."""
    if most is not None and most < k:
        raise CocoTasksError(f"--max-annotators-per-item must be at least K ({k}), got {most}")
    if target is not None and not 0 <= target <= 1:
        raise CocoTasksError(f"--agreement-target must be between 0 and 1, got {target}")
    with write_tx(engine) as conn:
        if most is not None:
            set_setting(conn, "max_annotators_per_item", str(most))
        if target is not None:
            set_setting(conn, "agreement_target", repr(target))
        return redundancy_settings(conn, k)
