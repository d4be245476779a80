"""The campaign schema: its tables as SQLAlchemy ``MetaData``, created and upgraded by Alembic, and the settings."""

from __future__ import annotations

import functools
from pathlib import Path

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import (
    BigInteger,
    Column,
    Connection,
    Engine,
    Float,
    ForeignKey,
    Index,
    Integer,
    MetaData,
    String,
    Table,
    Text,
    UniqueConstraint,
    inspect,
    literal_column,
)
from sqlalchemy.exc import InternalError, OperationalError

from cocotasks.annotate.db import (
    DEFAULT_ANNOTATORS_PER_ITEM,
    read_tx,
    refresh_statistics,
    run,
    scalar,
    set_setting,
    setting,
    sql,
    write_tx,
)
from cocotasks.io.errors import CocoTasksError

OPEN_ITEMS = "open_items"  # the counter of campaign items (not gold) still below their K + extra votes
GOLD = "gold"  # the split of gold items
HELD_OUT = 2  # users.suspended of an annotator held out by qualification
MIGRATIONS = Path(__file__).with_name("migrations")
RELEASE_REVISION = "0001"  # the schema of the last release before Alembic (its settings' schema_version 4)
RELEASE_SCHEMA_VERSION = 4

metadata = MetaData()
Table("settings", metadata, Column("key", String(64), primary_key=True), Column("value", Text, nullable=False))
# suspended: why the user's votes do not count: 0 they count, 1 suspended (no login), HELD_OUT (2) held out by
# qualification (logs in, gets no live job); qualification: NULL while in progress (see .qualification)
Table(
    "users", metadata,
    Column("id", Integer, primary_key=True),
    Column("name", String(120), nullable=False, unique=True),
    Column("role", String(16), nullable=False),
    Column("password_hash", Text, nullable=False),
    Column("created_at", Float, nullable=False),
    Column("suspended", Integer, nullable=False, server_default="0"),
    Column("qualification", String(16)),
    Column("qualification_score", Float),
)
Table(
    "tasks", metadata,
    Column("number", Integer, primary_key=True, autoincrement=False),
    Column("name", Text, nullable=False),
    Column("prompt", Text, nullable=False),
)
Table(  # coco: the COCO image record, as imported (JSON)
    "images", metadata,
    Column("id", Integer, primary_key=True, autoincrement=False),
    Column("path", Text, nullable=False),
    Column("width", Integer, nullable=False),
    Column("height", Integer, nullable=False),
    Column("coco", Text, nullable=False),
)
Table(  # polygons: display outlines [[x, y, ...], ...]; coco: the annotation record
    "objects", metadata,
    Column("id", BigInteger, primary_key=True, autoincrement=False),
    Column("image_id", Integer, ForeignKey("images.id"), nullable=False, index=True),
    Column("category_id", Integer, nullable=False),
    Column("iscrowd", Integer, nullable=False),
    Column("polygons", Text, nullable=False),
    Column("coco", Text, nullable=False),
)
# position: order in the task's image list; split "gold": a gold item (known answers, never exported);
# extra: annotators beyond K (adaptive redundancy)
items = Table(
    "items", metadata,
    Column("id", Integer, primary_key=True),
    Column("task", Integer, ForeignKey("tasks.number"), nullable=False),
    Column("image_id", Integer, ForeignKey("images.id"), nullable=False),
    Column("split", String(8), nullable=False),
    Column("position", Integer, nullable=False),
    Column("done_count", Integer, nullable=False),
    Column("extra", Integer, nullable=False, server_default="0"),
    UniqueConstraint("task", "image_id", name="uq_items_task_image"),
    Index("ix_items_done", "done_count", "id"),
)
# open started items: key below K (see open_item_filter)
Index("ix_items_started", literal_column("(done_count - extra)"), sqlite_where=items.c.done_count > 0,
      postgresql_where=items.c.done_count > 0)
Table(
    "leases", metadata,
    Column("id", Integer, primary_key=True),
    Column("item_id", Integer, ForeignKey("items.id"), nullable=False, index=True),
    Column("user_id", Integer, ForeignKey("users.id"), nullable=False, index=True),
    Column("expires_at", Float, nullable=False, index=True),
    UniqueConstraint("item_id", "user_id", name="uq_leases_item_user"),
)
Table(  # selected: sorted ids (JSON list)
    "submissions", metadata,
    Column("id", Integer, primary_key=True),
    Column("item_id", Integer, ForeignKey("items.id"), nullable=False, index=True),
    Column("user_id", Integer, ForeignKey("users.id"), nullable=False, index=True),
    Column("selected", Text, nullable=False),
    Column("none_suitable", Integer, nullable=False),
    Column("created_at", Float, nullable=False),
    Column("updated_at", Float, nullable=False),
    UniqueConstraint("user_id", "item_id", name="uq_submissions_user_item"),
)
Table(  # id: SHA-256 of the cookie's token
    "sessions", metadata,
    Column("id", String(64), primary_key=True),
    Column("user_id", Integer, ForeignKey("users.id"), nullable=False, index=True),
    Column("created_at", Float, nullable=False),
    Column("last_seen", Float, nullable=False),
)
Table(
    "login_failures", metadata,
    Column("id", Integer, primary_key=True),
    Column("name", String(120), nullable=False),
    Column("address", String(64), nullable=False),
    Column("at", Float, nullable=False, index=True),
    Index("ix_login_failures_name", "name", "at"),
    Index("ix_login_failures_address", "address", "at"),
)
Table(
    "gold_answers", metadata,
    Column("item_id", Integer, ForeignKey("items.id"), primary_key=True),
    Column("ann_id", BigInteger, ForeignKey("objects.id"), primary_key=True),
    Column("label", Integer, nullable=False),
)
Table(  # the campaign's fitted annotator model (see submissions.py): the latest row is in force
    "annotator_models", metadata,
    Column("id", Integer, primary_key=True),
    Column("votes", BigInteger, nullable=False),
    Column("ballots", BigInteger, nullable=False),
    Column("fitted_at", Float, nullable=False),
    Column("model", Text, nullable=False),
)
Table(  # stored counts: the open items (see OPEN_ITEMS) and the refit claim (see refit.py)
    "counters", metadata,
    Column("name", String(32), primary_key=True),
    Column("value", BigInteger, nullable=False),
)


def _table_names(engine: Engine) -> set[str]:
    try:
        return set(inspect(engine).get_table_names())
    except OperationalError as exc:
        raise CocoTasksError(f"cannot open the database ({exc.orig})") from None


def _alembic(conn: Connection) -> Config:
    """Alembic's configuration for the migrations shipped in this package, run on ``conn``."""
    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS))
    config.attributes["connection"] = conn
    return config


def head_revision() -> str:
    """The newest schema revision this cocotasks knows."""
    return _scripts().get_current_head()


def revision(engine: Engine) -> str | None:
    """The schema revision the database holds (None: none recorded)."""
    with read_tx(engine) as conn:
        return MigrationContext.configure(conn).get_current_revision()


def init_schema(engine: Engine, annotators_per_item: int = DEFAULT_ANNOTATORS_PER_ITEM) -> str:
    """Create the schema, or bring an older one up to date with Alembic (every row kept); returns
    ``"created"``, ``"upgraded"`` or ``"up to date"``.

    A database of the last release before Alembic (no ``alembic_version``, settings' ``schema_version`` 4)
    is first stamped with :data:`RELEASE_REVISION`, the revision that describes it.
    """
    names = _table_names(engine)
    fresh = "settings" not in names
    if not fresh and "alembic_version" not in names:
        version = _release_schema_version(engine)
        if version != RELEASE_SCHEMA_VERSION:
            raise CocoTasksError(
                f"the database has schema version {version}: upgrade it with the release of schema version "
                f"{RELEASE_SCHEMA_VERSION} first (`cocotasks annotate init` there), then run init here"
            )
    before = None if fresh else (revision(engine) or RELEASE_REVISION)
    if before is not None and before not in _known_revisions():
        raise CocoTasksError(f"the database has schema revision {before}, unknown to this cocotasks "
                             f"(its newest: {head_revision()})")
    with write_tx(engine) as conn:
        if not fresh and "alembic_version" not in names:
            command.stamp(_alembic(conn), RELEASE_REVISION)
        command.upgrade(_alembic(conn), "head")
        if fresh:
            set_setting(conn, "annotators_per_item", str(annotators_per_item))
    refresh_statistics(engine, ["items"])
    return "created" if fresh else ("up to date" if before == head_revision() else "upgraded")


def _known_revisions() -> set[str]:
    return {script.revision for script in _scripts().walk_revisions()}


@functools.cache
def _scripts() -> ScriptDirectory:
    """The migrations shipped with the package, read once per process (they cannot change while it runs)."""
    return ScriptDirectory(str(MIGRATIONS))


def _release_schema_version(engine: Engine) -> int:
    """The ``schema_version`` setting of a database made before Alembic (0 when there is none)."""
    with read_tx(engine) as conn:
        return int(setting(conn, "schema_version", "0"))


def check_schema(engine: Engine) -> None:
    """Fail with a clear message unless the database holds this version's schema (see :func:`init_schema`)."""
    if "settings" not in _table_names(engine):
        raise CocoTasksError("the database is not initialised: run `cocotasks annotate init --db URL` first")
    found, head = revision(engine), head_revision()
    if found != head:
        raise CocoTasksError(
            f"the database has schema revision {found or 'from before Alembic'}, this cocotasks needs {head}: "
            "run `cocotasks annotate init --db URL` to upgrade it"
        )


def check_writable(engine: Engine) -> None:
    """Fail with a clear message unless the campaign database takes a write (a server needs that)."""
    try:
        with write_tx(engine) as conn:
            conn.execute(sql("""UPDATE settings SET value = value WHERE "key" = 'annotators_per_item'"""))
    except (OperationalError, InternalError) as exc:
        reason = str(exc.orig).strip().splitlines()[0]
        raise CocoTasksError(f"the database cannot be written ({reason}): a server needs it writable") from None


def not_gold(table: str = "") -> str:
    """The condition that an item is a campaign item, not a gold one, on the columns of ``table`` (an alias or
    name; none: unqualified)."""
    column = f"{table}." if table else ""
    return f"{column}split <> '{GOLD}'"


def open_item_filter(table: str = "") -> str:
    """The condition that a campaign item is open, K bound as ``:k``, on the columns of ``table`` (an alias
    or name; none: unqualified), in the form ``ix_items_started`` is keyed on (``done_count - extra``)."""
    column = f"{table}." if table else ""
    return f"{column}done_count - {column}extra < :k AND {not_gold(table)}"


OPEN_ITEM_FILTER = open_item_filter()


def recount_open_items(conn: Connection, k: int) -> int:
    """Count the open items afresh (a full scan, for ``init``) and store the count; returns it.

    The hot path reads the stored count instead of scanning: every write that changes it adjusts it in the
    same transaction (:func:`~cocotasks.annotate.submissions.add_open_items`).
    """
    count = scalar(conn, f"SELECT COUNT(*) FROM items WHERE {OPEN_ITEM_FILTER}", {"k": k})
    if not run(conn, "UPDATE counters SET value = :v WHERE name = :n", {"v": count, "n": OPEN_ITEMS}):
        run(conn, "INSERT INTO counters (name, value) VALUES (:n, :v)", {"n": OPEN_ITEMS, "v": count})
    return count


def stored_open_items(conn: Connection) -> int:
    """The stored count of open items."""
    return scalar(conn, "SELECT value FROM counters WHERE name = :n", {"n": OPEN_ITEMS})
