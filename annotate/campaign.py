"""The campaign: its database's engine and the settings every request needs, opened once per process.

Everything else is plain functions over a connection or an engine, grouped by what they do: users in
:mod:`.accounts`, login sessions in :mod:`.sessions`, failed logins in :mod:`.throttle`, leases and gold in
:mod:`.queue`, votes in :mod:`.submissions`, import in :mod:`.importer`, the dataset in :mod:`.export`.
Rules kept whatever calls them: an item never gets more than K annotators (done + leased); a submission
is one transaction, idempotent per (annotator, item), and names only selectable objects of the item's
image; an annotator only ever sees their own votes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from sqlalchemy import Engine

from cocotasks.annotate.db import DEFAULT_WAIT_SECONDS, make_engine, read_tx, stored_annotators_per_item, write_tx
from cocotasks.annotate.import_cache import ImportedRows
from cocotasks.annotate.schema import (
    DEFAULT_ANNOTATORS_PER_ITEM,
    check_schema,
    init_schema,
    recount_open_items,
)
from cocotasks.io.errors import CocoTasksError

DEFAULT_LEASE_SECONDS = 15 * 60  # how long a job stays reserved for its annotator
DEFAULT_IDLE_SECONDS = 8 * 3600  # a login session unused this long ends
DEFAULT_LIFETIME_SECONDS = 24 * 3600  # and any session this old


@dataclass(frozen=True)
class Campaign:
    """The campaign database behind one engine, its K, lease and session times, and this process's
    :class:`~cocotasks.annotate.import_cache.ImportedRows`."""

    engine: Engine
    annotators_per_item: int  # K: how many annotators each (task, image) item gets
    lease_seconds: float = DEFAULT_LEASE_SECONDS
    session_idle_seconds: float = DEFAULT_IDLE_SECONDS
    session_lifetime_seconds: float = DEFAULT_LIFETIME_SECONDS
    imported: ImportedRows = field(default_factory=ImportedRows, compare=False)

    @classmethod
    def open(cls, url: str, lease_seconds: float = DEFAULT_LEASE_SECONDS, wait_seconds: float = DEFAULT_WAIT_SECONDS,
             session_idle_seconds: float = DEFAULT_IDLE_SECONDS,
             session_lifetime_seconds: float = DEFAULT_LIFETIME_SECONDS) -> Campaign:
        """Open the campaign at ``url`` (an SQLAlchemy URL or an SQLite file path) made by ``init``.

        ``wait_seconds``: the longest a request waits for the database (see :mod:`.db`).
        """
        engine = make_engine(url, wait_seconds)
        check_schema(engine)
        return cls(engine, _stored_k(engine), lease_seconds, session_idle_seconds, session_lifetime_seconds)

    @classmethod
    def create(cls, url: str, annotators_per_item: int = DEFAULT_ANNOTATORS_PER_ITEM) -> Campaign:
        """Create (or upgrade) the campaign schema at ``url`` and open it (its open items counted afresh)."""
        if annotators_per_item < 1:
            raise CocoTasksError(f"--annotators-per-item must be at least 1, got {annotators_per_item}")
        engine = make_engine(url)
        init_schema(engine, annotators_per_item)
        k = _stored_k(engine)
        with write_tx(engine) as conn:
            recount_open_items(conn, k)
        return cls(engine, k)

    def close(self) -> None:
        """Release the engine's connections."""
        self.engine.dispose()


def _stored_k(engine: Engine) -> int:
    with read_tx(engine) as conn:
        return stored_annotators_per_item(conn)
