"""Refitting the campaign's annotator model as votes arrive, off the request path, and the items it changes.

A server process runs a :class:`Refitter`: a daemon thread, started with the app, that, every few seconds while
the stop rule is on, asks whether a refit is due. The cheap check estimates the counted votes from the
submissions' count (the stored model knows its votes per submission); only when
:func:`~cocotasks.stopping.refit_due` says yes does it claim the refit (one process of all the campaign's servers
at a time), read every vote through the one filter (:func:`~cocotasks.annotate.submissions.campaign_votes`,
counted), fit, and store the model for every process (:func:`~cocotasks.annotate.submissions.save_model`). A
refit is due every :data:`REFIT_EVERY_VOTES` counted votes or every :data:`REFIT_GROWTH` more, whichever is later
(the trial's schedule, ``docs/quality.md``; its cost is measured in ``docs/benchmarks.md``).

The state of an item is a function of its votes and the model, so a refit also moves the items whose state it
changed: an item it unsettles gets one more annotator (up to M), an item it settles while it waits for one
more loses that place (when no live lease holds it). Each change is guarded by the item's vote count as the
fit read it: an item that got a vote meanwhile is left to the rule at that vote.
"""

from __future__ import annotations

import logging
import threading
import time
import weakref

import pandas as pd
from sqlalchemy import Connection, Engine
from sqlalchemy.exc import IntegrityError

from cocotasks.annotate.db import read_tx, rows, run, scalar, stored_annotators_per_item, write_tx
from cocotasks.annotate.schema import not_gold
from cocotasks.annotate.submissions import (
    StoredModel,
    add_open_items,
    campaign_table,
    campaign_votes,
    save_model,
    stop_rule,
    stored_model,
)
from cocotasks.stopping import OPEN, SETTLED, AnnotatorModel, StopRule, fit_model, item_states, refit_due
from cocotasks.vote_table import VoteTable

REFIT_EVERY_VOTES = 500
REFIT_GROWTH = 0.1
REFIT_CHECK_SECONDS = 5.0
CLAIM = "refit_claim"  # counters row: until when (epoch seconds) one process holds the refit
CLAIM_SECONDS = 120
log = logging.getLogger(__name__)

REOPEN = ("UPDATE items SET extra = extra + 1 WHERE id = :i AND done_count = :n AND done_count >= :k + extra "
          "AND :k + extra < :m")
CLOSE = ("UPDATE items SET extra = done_count - :k WHERE id = :i AND done_count = :n AND done_count < :k + extra "
         "AND NOT EXISTS (SELECT 1 FROM leases l WHERE l.item_id = items.id AND l.expires_at > :now)")


def refit(engine: Engine, every: int = REFIT_EVERY_VOTES, growth: float = REFIT_GROWTH,
          force: bool = False) -> dict | None:
    """Refit and store the model when the stop rule is on and a refit is due (``force``: due now); None when
    nothing was done, else ``{"votes", "reopened", "closed", "seconds"}``."""
    began = time.perf_counter()
    with read_tx(engine) as conn:
        k = stored_annotators_per_item(conn)
        rule = stop_rule(conn, k)
        if rule is None:  # (a campaign without the rule: one settings read every few seconds, nothing more)
            return None
        stored = stored_model(conn)
        ballots = scalar(conn, "SELECT COALESCE(MAX(id), 0) FROM submissions")
        if not (force or (ballots != stored.ballots and _maybe_due(stored, ballots, every, growth))):
            return None
    if not _claim(engine):
        return None
    try:
        with read_tx(engine) as conn:
            ballots = scalar(conn, "SELECT COALESCE(MAX(id), 0) FROM submissions")
            table = campaign_table(campaign_votes(conn)).counted()
        if not (force or refit_due(stored.model, table.n_votes, every, growth)):
            return None
        model = fit_model(table)
        with write_tx(engine) as conn:
            save_model(conn, model, ballots)
            reopened, closed = reconcile(conn, table, model, rule)
    finally:
        with write_tx(engine) as conn:
            run(conn, "UPDATE counters SET value = 0 WHERE name = :n", {"n": CLAIM})
    return {"votes": model.votes, "reopened": reopened, "closed": closed, "seconds": time.perf_counter() - began}


def _maybe_due(stored: StoredModel, ballots: int, every: int, growth: float) -> bool:
    """The cheap check: a refit may be due, by the votes ``ballots`` submissions hold at the stored model's votes
    per submission (before the first fit: whenever there are new submissions; the exact check follows)."""
    if not stored.ballots:
        return True
    estimate = stored.model.votes * ballots / stored.ballots
    return refit_due(stored.model, int(estimate), every, growth)


def _claim(engine: Engine) -> bool:
    """Take the campaign's refit for this process, unless another holds it (for at most :data:`CLAIM_SECONDS`)."""
    now = int(time.time())
    try:
        with write_tx(engine) as conn:
            if run(conn, "UPDATE counters SET value = :u WHERE name = :n AND value <= :now",
                   {"u": now + CLAIM_SECONDS, "n": CLAIM, "now": now}):
                return True
            if scalar(conn, "SELECT 1 FROM counters WHERE name = :n", {"n": CLAIM}) is None:
                run(conn, "INSERT INTO counters (name, value) VALUES (:n, :u)", {"n": CLAIM, "u": now + CLAIM_SECONDS})
                return True
    except IntegrityError:  # another process inserted the claim first: it holds it
        pass
    return False


def reconcile(conn: Connection, table: VoteTable, model: AnnotatorModel, rule: StopRule) -> tuple[int, int]:
    """Move the items whose state under ``model`` (of the counted votes ``table``) differs from the queue's;
    returns how many were reopened and how many closed (see the module)."""
    states = item_states(table, model, rule)
    found = rows(conn, f"SELECT id, task, image_id, done_count, extra FROM items WHERE {not_gold()} "
                       "AND done_count >= :k", {"k": rule.min_annotators})
    items = pd.DataFrame(list(map(tuple, found)), columns=["id", "task", "image", "done_count", "extra"])
    merged = items.merge(states, on=["task", "image"])
    merged = merged[merged["done_count"] == merged["annotators"]]
    code = merged["state"].cat.codes
    full = merged["done_count"] >= rule.min_annotators + merged["extra"]
    params = {"k": rule.min_annotators, "m": rule.max_annotators, "now": time.time()}
    reopened = sum(run(conn, REOPEN, {**params, "i": int(i), "n": int(n)})
                   for i, n in merged.loc[(code == OPEN) & full, ["id", "done_count"]].itertuples(index=False))
    closed = sum(run(conn, CLOSE, {**params, "i": int(i), "n": int(n)})
                 for i, n in merged.loc[(code == SETTLED) & ~full, ["id", "done_count"]].itertuples(index=False))
    add_open_items(conn, reopened - closed)
    return reopened, closed


class Refitter:
    """The refits of one server process: a daemon thread that :func:`~cocotasks.annotate.app.create_app` starts
    (gunicorn runs it in each worker, after the fork: :mod:`.serve`), checking every ``seconds`` (0: never) for a
    refit due every ``every`` votes (see :func:`refit`); it ends with its engine."""

    def __init__(self, engine: Engine, seconds: float = REFIT_CHECK_SECONDS, every: int = REFIT_EVERY_VOTES) -> None:
        self.engine = weakref.ref(engine)
        self.seconds = seconds
        self.every = every

    def start(self) -> None:
        """Start this process's thread (none when ``seconds`` is 0); off the request path."""
        if self.seconds:
            threading.Thread(target=self._loop, name="cocotasks-refit", daemon=True).start()

    def _loop(self) -> None:
        while True:
            time.sleep(self.seconds)
            engine = self.engine()
            if engine is None:
                return
            try:
                done = refit(engine, self.every)
            except Exception:  # a refit that failed (database gone a moment) is tried again at the next check
                log.warning("refit of the annotator model failed", exc_info=True)
            else:
                if done:
                    log.info("annotator model refitted on %(votes)d votes in %(seconds).2f s: %(reopened)d items "
                             "reopened, %(closed)d closed", done)
            del engine
