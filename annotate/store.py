"""The campaign store: one object over the campaign database, shared by the web app, CLI and demo.

Its parts live by concern: users in :mod:`.accounts`, login sessions in :mod:`.sessions`, failed
logins in :mod:`.throttle`, leases in :mod:`.queue`, choices in :mod:`.submissions`, the integrity
check in :mod:`.audit`. Rules kept whatever calls them: an item
never gets more than K annotators (done + leased); a submission is one transaction, idempotent per
(annotator, item), and names only selectable objects of the item's image; an annotator only ever
sees their own votes.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from sqlalchemy import Engine

from cocotasks.annotate.accounts import Accounts
from cocotasks.annotate.audit import CampaignAudit, audit_campaign
from cocotasks.annotate.db import DEFAULT_WAIT_SECONDS, make_engine, read_tx, write_tx
from cocotasks.annotate.import_cache import ImportedRows
from cocotasks.annotate.importer import apply_import, plan_import
from cocotasks.annotate.open_items import recount_open_items
from cocotasks.annotate.queue import DEFAULT_LEASE_SECONDS, Queue
from cocotasks.annotate.schema import (
    DEFAULT_ANNOTATORS_PER_ITEM,
    check_schema,
    check_writable,
    init_schema,
    setting,
)
from cocotasks.annotate.sessions import DEFAULT_IDLE_SECONDS, DEFAULT_LIFETIME_SECONDS, Sessions
from cocotasks.annotate.submissions import Submissions
from cocotasks.annotate.throttle import LoginThrottle
from cocotasks.catalogue import Catalogue
from cocotasks.io.errors import CocoTasksError


class Store(Accounts, Sessions, LoginThrottle, Queue, Submissions):
    """The campaign database behind one engine; every method is one transaction."""

    def __init__(
        self,
        engine: Engine,
        lease_seconds: float = DEFAULT_LEASE_SECONDS,
        session_idle_seconds: float = DEFAULT_IDLE_SECONDS,
        session_lifetime_seconds: float = DEFAULT_LIFETIME_SECONDS,
    ) -> None:
        """Wrap an engine whose database holds the schema (see :meth:`open` and :meth:`create`)."""
        self.engine = engine
        self.lease_seconds = lease_seconds
        self.session_idle_seconds = session_idle_seconds
        self.session_lifetime_seconds = session_lifetime_seconds
        with read_tx(engine) as conn:
            k = setting(conn, "annotators_per_item", str(DEFAULT_ANNOTATORS_PER_ITEM))
        self.annotators_per_item = int(k)  # K: how many annotators each (task, image) item gets
        self.imported = ImportedRows()

    @classmethod
    def open(cls, url: str, lease_seconds: float = DEFAULT_LEASE_SECONDS, wait_seconds: float = DEFAULT_WAIT_SECONDS,
             **session_seconds: float) -> Store:
        """Open the campaign at ``url`` (an SQLAlchemy URL or an SQLite file path) made by ``init``.

        ``wait_seconds``: the longest a request waits for the database (see :mod:`.db`); ``session_seconds``:
        ``session_idle_seconds`` and ``session_lifetime_seconds`` (see :mod:`.sessions`).
        """
        engine = make_engine(url, wait_seconds)
        check_schema(engine)
        return cls(engine, lease_seconds, **session_seconds)

    @classmethod
    def create(cls, url: str, annotators_per_item: int = DEFAULT_ANNOTATORS_PER_ITEM) -> Store:
        """Create (or upgrade) the campaign schema at ``url`` and open it (its open items counted afresh)."""
        if annotators_per_item < 1:
            raise CocoTasksError(f"--annotators-per-item must be at least 1, got {annotators_per_item}")
        engine = make_engine(url)
        init_schema(engine, annotators_per_item)
        store = cls(engine)
        with write_tx(engine) as conn:
            recount_open_items(conn, store.annotators_per_item)
        return store

    def close(self) -> None:
        """Release the engine's connections."""
        self.engine.dispose()

    def import_campaign(
        self,
        instances: Iterable[str | Path],
        lists_dir: str | Path,
        images_dir: str | Path,
        tasks: list[int] | None = None,
        catalogue: Catalogue | None = None,
        progress: bool = True,
    ) -> dict[str, int]:
        """Import images, objects and items from instances files, image lists and an image folder."""
        plan = plan_import(instances, lists_dir, images_dir, tasks=tasks, catalogue=catalogue, progress=progress)
        return apply_import(self.engine, plan)

    def check_writable(self) -> None:
        """Fail with a clear message unless the database takes a write."""
        check_writable(self.engine)

    def audit(self) -> CampaignAudit:
        """What an integrity check compares: votes per item, open leases, every stored choice."""
        return audit_campaign(self.engine)
