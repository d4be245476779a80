"""The campaign's per-annotator quality table (``annotate quality`` and the admin page), read from the database."""

from __future__ import annotations

import numpy as np
import pandas as pd
from sqlalchemy import Connection, Engine

from cocotasks.annotate.campaign import DEFAULT_LEASE_SECONDS
from cocotasks.annotate.db import qualification_rule, read_tx, rows, sql
from cocotasks.annotate.schema import GOLD
from cocotasks.annotate.submissions import campaign_table, campaign_votes, gold_answers, gold_items
from cocotasks.qualification import ADMITTED, NOT_QUALIFIED, QUALIFIED
from cocotasks.quality import gold_accuracy, quality_table
from cocotasks.vote_table import VoteTable

QUALIFICATION_LABELS = {QUALIFIED: "qualified", NOT_QUALIFIED: "not qualified", ADMITTED: "let in by admin"}


def campaign_quality(
    engine: Engine, pause_seconds: float = DEFAULT_LEASE_SECONDS, tables: dict[str, VoteTable] | None = None
) -> pd.DataFrame:
    """One row per annotator who finished a job (suspended and held-out ones included, so that one sees why).

    Agreement and Dawid–Skene use every campaign vote (one model over the whole campaign); gold
    accuracy the gold items' votes; seconds per job is the median time between an annotator's
    consecutive submissions, pauses longer than ``pause_seconds`` left out. ``tables``: the campaign's votes
    (:func:`~cocotasks.annotate.submissions.campaign_votes`) when the caller has read them already; else read here.
    A qualification campaign adds ``qualification`` (the state, see :func:`qualification_states`) and
    ``qualification_score``.
    """
    with read_tx(engine) as conn:
        tables = campaign_votes(conn) if tables is None else tables
        answers = gold_answers(conn)
        states = qualification_states(conn)
        rows = conn.execute(sql(
            "SELECT u.name, s.created_at, i.split FROM submissions s JOIN users u ON u.id = s.user_id "
            "JOIN items i ON i.id = s.item_id ORDER BY u.name, s.created_at")).all()
    jobs: dict[str, int] = {}
    times: dict[str, list[float]] = {}
    for name, created, split in rows:
        jobs[name] = jobs.get(name, 0) + (split != "gold")
        times.setdefault(name, []).append(created)
    seconds = {}
    for name, stamps in times.items():
        gaps = np.diff(stamps)
        gaps = gaps[gaps <= pause_seconds]
        if len(gaps):
            seconds[name] = float(np.median(gaps))
    gold = gold_accuracy(tables[GOLD], answers) if GOLD in tables else {}
    frame = quality_table(campaign_table(tables), gold=gold, seconds_per_job=seconds, jobs=jobs)
    if states:  # a qualification campaign: each annotator's state and score
        shown = [states.get(name, ("", None)) for name in frame.annotator]
        frame["qualification"] = [state for state, _ in shown]
        frame["qualification_score"] = np.array([np.nan if score is None else score for _, score in shown])
    return frame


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
    return {name: (QUALIFICATION_LABELS[state] if state else f"in progress {min(done, jobs)}/{jobs}", score)
            for name, state, score, done in found}
