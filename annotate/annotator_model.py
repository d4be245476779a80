"""The campaign's annotator model in the database: stored by the refit, read (from a recent copy) by every process.

One row of ``annotator_models`` per fit, the latest in force (older rows are removed when a new one is
stored); without one the rule uses :data:`~cocotasks.stopping.PRIOR_MODEL`. ``ballots`` is how many
submissions the campaign held when the fitted votes were read (the refit's cheap check, see :mod:`.refit`).
"""

from __future__ import annotations

import time
import weakref
from dataclasses import dataclass

import numpy as np
import orjson
from sqlalchemy import Connection, Engine

from cocotasks.annotate.db import first, run
from cocotasks.stopping import PRIOR_MODEL, AnnotatorModel

MODEL_MAX_AGE_SECONDS = 2.0  # as the settings (schema.SETTINGS_MAX_AGE_SECONDS): a refit applies within this


@dataclass(frozen=True)
class StoredModel:
    """A model as stored: the model, the submissions there were when its votes were read, its row id."""

    model: AnnotatorModel
    ballots: int
    id: int


PRIOR = StoredModel(PRIOR_MODEL, 0, 0)
_recent: weakref.WeakKeyDictionary[Engine, tuple[float, StoredModel]] = weakref.WeakKeyDictionary()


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
    """The model in force, from this process's copy read at most :data:`MODEL_MAX_AGE_SECONDS` ago (the hot path
    reads no model per request)."""
    now = time.monotonic()
    copy = _recent.get(conn.engine)
    if copy is None or now - copy[0] > MODEL_MAX_AGE_SECONDS:
        copy = now, stored_model(conn)
        _recent[conn.engine] = copy
    return copy[1].model


def save_model(conn: Connection, model: AnnotatorModel, ballots: int) -> None:
    """Store ``model`` (fitted on the votes of ``ballots`` submissions) as the one in force; this process's
    :func:`current_model` sees it at once."""
    run(conn, "DELETE FROM annotator_models")
    run(conn, "INSERT INTO annotator_models (votes, ballots, fitted_at, model) VALUES (:v, :b, :t, :m)",
        {"v": model.votes, "b": ballots, "t": time.time(), "m": encode(model)})
    _recent.pop(conn.engine, None)
