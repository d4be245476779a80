"""The campaign's per-annotator quality table (``annotate quality`` and the admin page), read from the database."""

from __future__ import annotations

import numpy as np
import pandas as pd
from sqlalchemy import Engine

from cocotasks.aggregation import VoteTable
from cocotasks.annotate.db import read_tx, sql
from cocotasks.annotate.export import collect_votes, merge_splits
from cocotasks.annotate.gold import gold_answers
from cocotasks.annotate.queue import DEFAULT_LEASE_SECONDS
from cocotasks.io.votes import Votes
from cocotasks.quality import gold_accuracy, quality_table


def campaign_quality(
    engine: Engine, pause_seconds: float = DEFAULT_LEASE_SECONDS, votes: dict[str, Votes] | None = None
) -> pd.DataFrame:
    """One row per annotator who finished a job (suspended ones included, so that one sees why).

    Agreement and Dawid–Skene use every campaign vote (one model over the whole campaign); gold
    accuracy the gold items' votes; seconds per job is the median time between an annotator's
    consecutive submissions, pauses longer than ``pause_seconds`` left out. ``votes``: the campaign's votes
    (``collect_votes(conn, suspended=True)``) when the caller has read them already; else read here.
    """
    with read_tx(engine) as conn:
        votes = merge_splits(collect_votes(conn, suspended=True) if votes is None else votes)
        gold_votes = merge_splits(collect_votes(conn, gold=True, suspended=True))
        answers = gold_answers(conn)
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
    gold = gold_accuracy(VoteTable.from_votes(gold_votes), answers) if gold_votes else {}
    return quality_table(VoteTable.from_votes(votes), gold=gold, seconds_per_job=seconds, jobs=jobs)
