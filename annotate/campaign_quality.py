"""The campaign's per-annotator quality table (``annotate quality`` and the admin page), read from the database."""

from __future__ import annotations

import numpy as np
import pandas as pd
from sqlalchemy import Engine

from cocotasks.annotate.db import read_tx, sql
from cocotasks.annotate.export import campaign_table, campaign_votes
from cocotasks.annotate.gold import gold_answers
from cocotasks.annotate.qualification import qualification_states
from cocotasks.annotate.queue import DEFAULT_LEASE_SECONDS
from cocotasks.annotate.schema import GOLD
from cocotasks.quality import gold_accuracy, quality_table
from cocotasks.vote_table import VoteTable


def campaign_quality(
    engine: Engine, pause_seconds: float = DEFAULT_LEASE_SECONDS, tables: dict[str, VoteTable] | None = None
) -> pd.DataFrame:
    """One row per annotator who finished a job (suspended and held-out ones included, so that one sees why).

    Agreement and Dawid–Skene use every campaign vote (one model over the whole campaign); gold
    accuracy the gold items' votes; seconds per job is the median time between an annotator's
    consecutive submissions, pauses longer than ``pause_seconds`` left out. ``tables``: the campaign's votes
    (:func:`~cocotasks.annotate.export.campaign_votes`) when the caller has read them already; else read here.
    A qualification campaign adds ``qualification`` (the state, see :func:`.qualification_states`) and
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
