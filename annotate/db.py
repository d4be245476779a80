"""The campaign database: schema, engines for SQLite (WAL) and PostgreSQL, and transaction helpers."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from pathlib import Path

from sqlalchemy import (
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
    create_engine,
    event,
    inspect,
    text,
)
from sqlalchemy.exc import ArgumentError, OperationalError

from cocotasks.errors import CocoTasksError

SCHEMA_VERSION = 1
DEFAULT_ANNOTATORS_PER_ITEM = 5

metadata = MetaData()

settings = Table(
    "settings",
    metadata,
    Column("key", String(64), primary_key=True),
    Column("value", Text, nullable=False),
)
users = Table(
    "users",
    metadata,
    Column("id", Integer, primary_key=True),
    Column("name", String(120), nullable=False, unique=True),
    Column("role", String(16), nullable=False),
    Column("password_hash", Text, nullable=False),
    Column("created_at", Float, nullable=False),
)
tasks = Table(
    "tasks",
    metadata,
    Column("number", Integer, primary_key=True, autoincrement=False),
    Column("name", Text, nullable=False),
    Column("prompt", Text, nullable=False),
)
images = Table(
    "images",
    metadata,
    Column("id", Integer, primary_key=True, autoincrement=False),
    Column("path", Text, nullable=False),
    Column("width", Integer, nullable=False),
    Column("height", Integer, nullable=False),
    Column("coco", Text, nullable=False),  # the COCO image record, as imported (JSON)
)
objects = Table(
    "objects",
    metadata,
    Column("id", Integer, primary_key=True, autoincrement=False),
    Column("image_id", Integer, ForeignKey("images.id"), nullable=False, index=True),
    Column("category_id", Integer, nullable=False),
    Column("iscrowd", Integer, nullable=False),
    Column("polygons", Text, nullable=False),  # display outlines [[x, y, ...], ...] (JSON)
    Column("coco", Text, nullable=False),  # the COCO annotation record, as imported (JSON)
)
items = Table(
    "items",
    metadata,
    Column("id", Integer, primary_key=True),
    Column("task", Integer, ForeignKey("tasks.number"), nullable=False),
    Column("image_id", Integer, ForeignKey("images.id"), nullable=False),
    Column("split", String(8), nullable=False),
    Column("position", Integer, nullable=False),  # order in the task's image list
    Column("done_count", Integer, nullable=False, default=0),
    UniqueConstraint("task", "image_id", name="uq_items_task_image"),
    Index("ix_items_done", "done_count", "id"),
)
leases = Table(
    "leases",
    metadata,
    Column("id", Integer, primary_key=True),
    Column("item_id", Integer, ForeignKey("items.id"), nullable=False, index=True),
    Column("user_id", Integer, ForeignKey("users.id"), nullable=False, index=True),
    Column("expires_at", Float, nullable=False, index=True),
    UniqueConstraint("item_id", "user_id", name="uq_leases_item_user"),
)
submissions = Table(
    "submissions",
    metadata,
    Column("id", Integer, primary_key=True),
    Column("item_id", Integer, ForeignKey("items.id"), nullable=False, index=True),
    Column("user_id", Integer, ForeignKey("users.id"), nullable=False, index=True),
    Column("selected", Text, nullable=False),  # sorted chosen annotation ids (JSON list)
    Column("none_suitable", Integer, nullable=False),
    Column("created_at", Float, nullable=False),
    Column("updated_at", Float, nullable=False),
    UniqueConstraint("user_id", "item_id", name="uq_submissions_user_item"),
)


def database_url(value: str) -> str:
    """Turn a ``--db`` value into an SQLAlchemy URL: a plain path means an SQLite file."""
    if "://" not in value:
        return f"sqlite:///{Path(value).expanduser().resolve()}"
    if value.startswith(("postgresql://", "postgres://")):
        return "postgresql+psycopg://" + value.split("://", 1)[1]
    return value


def make_engine(url: str) -> Engine:
    """An engine for ``url``; SQLite gets WAL, a busy timeout and explicit (IMMEDIATE) write transactions."""
    url = database_url(url)
    try:
        if url.startswith("sqlite"):
            engine = create_engine(
                url, connect_args={"timeout": 30, "check_same_thread": False}, pool_size=16, max_overflow=16
            )
            _configure_sqlite(engine)
        else:
            engine = create_engine(url, pool_size=10, max_overflow=20, pool_pre_ping=True)
    except (ArgumentError, ImportError) as exc:
        raise CocoTasksError(f"--db {url}: cannot use this database URL ({exc})") from None
    return engine


def _configure_sqlite(engine: Engine) -> None:
    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection, _record) -> None:
        dbapi_connection.isolation_level = None  # we issue BEGIN ourselves
        cursor = dbapi_connection.cursor()
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute("PRAGMA synchronous=NORMAL")
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.execute("PRAGMA busy_timeout=30000")
        cursor.close()

    @event.listens_for(engine, "begin")
    def _on_begin(conn: Connection) -> None:
        mode = "IMMEDIATE" if conn.get_execution_options().get("write") else "DEFERRED"
        conn.exec_driver_sql(f"BEGIN {mode}")


def is_postgres(engine: Engine) -> bool:
    """Whether ``engine`` talks to PostgreSQL (row locks) rather than SQLite (serialised writes)."""
    return engine.dialect.name == "postgresql"


_sqlite_write_locks: dict[str, threading.Lock] = {}


@contextlib.contextmanager
def write_tx(engine: Engine) -> Iterator[Connection]:
    """A write transaction: ``BEGIN IMMEDIATE`` on SQLite, an ordinary one (plus row locks) on PostgreSQL.

    On SQLite, threads of one process also queue on a lock first: SQLite itself would make them
    poll the busy database with sleeps, which costs far more time than waiting in line.
    """
    lock = None
    if engine.dialect.name == "sqlite":
        lock = _sqlite_write_locks.setdefault(str(engine.url), threading.Lock())
    with contextlib.ExitStack() as stack:
        if lock is not None:
            stack.enter_context(lock)
        conn = stack.enter_context(engine.connect())
        conn.execution_options(write=True)
        with conn.begin():
            yield conn


@contextlib.contextmanager
def read_tx(engine: Engine) -> Iterator[Connection]:
    """A read-only transaction (a consistent snapshot on both databases)."""
    with engine.connect() as conn, conn.begin():
        yield conn


def init_schema(engine: Engine, annotators_per_item: int = DEFAULT_ANNOTATORS_PER_ITEM) -> str:
    """Create the schema or bring an older one up to date; returns ``"created"`` or ``"up to date"``."""
    try:
        existing = set(inspect(engine).get_table_names())
    except OperationalError as exc:
        raise CocoTasksError(f"cannot open the database ({exc.orig})") from None
    fresh = "settings" not in existing
    if not fresh:
        version = schema_version(engine)
        if version > SCHEMA_VERSION:
            raise CocoTasksError(
                f"the database has schema version {version}, newer than this cocotasks ({SCHEMA_VERSION})"
            )
    metadata.create_all(engine)  # adds any table a newer schema introduced
    with write_tx(engine) as conn:
        _set(conn, "schema_version", str(SCHEMA_VERSION))
        if fresh:
            _set(conn, "annotators_per_item", str(annotators_per_item))
    return "created" if fresh else "up to date"


def _set(conn: Connection, key: str, value: str) -> None:
    updated = conn.execute(text("UPDATE settings SET value = :v WHERE key = :k"), {"k": key, "v": value})
    if updated.rowcount == 0:
        conn.execute(text("INSERT INTO settings (key, value) VALUES (:k, :v)"), {"k": key, "v": value})


def schema_version(engine: Engine) -> int:
    """The schema version recorded in the database (0 when there is none)."""
    with read_tx(engine) as conn:
        value = conn.execute(text("SELECT value FROM settings WHERE key = 'schema_version'")).scalar()
    return int(value) if value is not None else 0


def check_schema(engine: Engine) -> None:
    """Fail with a clear message unless the database was initialised by this version's ``init``."""
    try:
        names = set(inspect(engine).get_table_names())
    except OperationalError as exc:
        raise CocoTasksError(f"cannot open the database ({exc.orig})") from None
    if "settings" not in names:
        raise CocoTasksError("the database is not initialised: run `cocotasks annotate init --db URL` first")
    version = schema_version(engine)
    if version != SCHEMA_VERSION or not set(metadata.tables) <= names:
        raise CocoTasksError(
            f"the database has schema version {version}, this cocotasks needs {SCHEMA_VERSION}: "
            "run `cocotasks annotate init --db URL` to upgrade it"
        )


def setting(conn: Connection, key: str, default: str) -> str:
    """A campaign setting stored in the database."""
    value = conn.execute(text("SELECT value FROM settings WHERE key = :k"), {"k": key}).scalar()
    return default if value is None else value
