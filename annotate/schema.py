"""The campaign schema as SQL, created and upgraded in place, and the campaign settings table."""

from __future__ import annotations

import time
import weakref

from sqlalchemy import Connection, Engine, inspect
from sqlalchemy.exc import InternalError, OperationalError

from cocotasks.annotate.counters import recount_open_items
from cocotasks.annotate.db import is_postgres, read_tx, rows, run, scalar, sql, write_tx
from cocotasks.io.errors import CocoTasksError

SCHEMA_VERSION = 4
DEFAULT_ANNOTATORS_PER_ITEM = 5

# {serial}: an auto-numbered integer key (SERIAL on PostgreSQL; INTEGER, the rowid, on SQLite)
TABLES = {
    "settings": """CREATE TABLE IF NOT EXISTS settings (
        "key" VARCHAR(64) NOT NULL PRIMARY KEY,
        value TEXT NOT NULL)""",
    "users": """CREATE TABLE IF NOT EXISTS users (
        id {serial} NOT NULL PRIMARY KEY,
        name VARCHAR(120) NOT NULL UNIQUE,
        role VARCHAR(16) NOT NULL,
        password_hash TEXT NOT NULL,
        created_at FLOAT NOT NULL,
        suspended INTEGER NOT NULL DEFAULT 0)""",
    "tasks": """CREATE TABLE IF NOT EXISTS tasks (
        number INTEGER NOT NULL PRIMARY KEY,
        name TEXT NOT NULL,
        prompt TEXT NOT NULL)""",
    "images": """CREATE TABLE IF NOT EXISTS images (
        id INTEGER NOT NULL PRIMARY KEY,
        path TEXT NOT NULL,
        width INTEGER NOT NULL,
        height INTEGER NOT NULL,
        coco TEXT NOT NULL)""",  # coco: the COCO image record, as imported (JSON)
    "objects": """CREATE TABLE IF NOT EXISTS objects (
        id BIGINT NOT NULL PRIMARY KEY,
        image_id INTEGER NOT NULL REFERENCES images (id),
        category_id INTEGER NOT NULL,
        iscrowd INTEGER NOT NULL,
        polygons TEXT NOT NULL,
        coco TEXT NOT NULL)""",  # polygons: display outlines [[x, y, ...], ...]; coco: the annotation record
    "items": """CREATE TABLE IF NOT EXISTS items (
        id {serial} NOT NULL PRIMARY KEY,
        task INTEGER NOT NULL REFERENCES tasks (number),
        image_id INTEGER NOT NULL REFERENCES images (id),
        split VARCHAR(8) NOT NULL,
        position INTEGER NOT NULL,
        done_count INTEGER NOT NULL,
        extra INTEGER NOT NULL DEFAULT 0,
        CONSTRAINT uq_items_task_image UNIQUE (task, image_id))""",  # position: order in the task's image list;
    # split "gold": a gold item (known answers, never exported); extra: annotators beyond K (adaptive redundancy)
    "leases": """CREATE TABLE IF NOT EXISTS leases (
        id {serial} NOT NULL PRIMARY KEY,
        item_id INTEGER NOT NULL REFERENCES items (id),
        user_id INTEGER NOT NULL REFERENCES users (id),
        expires_at FLOAT NOT NULL,
        CONSTRAINT uq_leases_item_user UNIQUE (item_id, user_id))""",
    "submissions": """CREATE TABLE IF NOT EXISTS submissions (
        id {serial} NOT NULL PRIMARY KEY,
        item_id INTEGER NOT NULL REFERENCES items (id),
        user_id INTEGER NOT NULL REFERENCES users (id),
        selected TEXT NOT NULL,
        none_suitable INTEGER NOT NULL,
        created_at FLOAT NOT NULL,
        updated_at FLOAT NOT NULL,
        CONSTRAINT uq_submissions_user_item UNIQUE (user_id, item_id))""",  # selected: sorted ids (JSON list)
    "sessions": """CREATE TABLE IF NOT EXISTS sessions (
        id VARCHAR(64) NOT NULL PRIMARY KEY,
        user_id INTEGER NOT NULL REFERENCES users (id),
        created_at FLOAT NOT NULL,
        last_seen FLOAT NOT NULL)""",  # id: SHA-256 of the cookie's token
    "login_failures": """CREATE TABLE IF NOT EXISTS login_failures (
        id {serial} NOT NULL PRIMARY KEY,
        name VARCHAR(120) NOT NULL,
        address VARCHAR(64) NOT NULL,
        at FLOAT NOT NULL)""",
    "gold_answers": """CREATE TABLE IF NOT EXISTS gold_answers (
        item_id INTEGER NOT NULL REFERENCES items (id),
        ann_id BIGINT NOT NULL REFERENCES objects (id),
        label INTEGER NOT NULL,
        PRIMARY KEY (item_id, ann_id))""",
    "counters": """CREATE TABLE IF NOT EXISTS counters (
        name VARCHAR(32) NOT NULL PRIMARY KEY,
        value BIGINT NOT NULL)""",  # stored counts (see counters.py), since version 4
}
# columns added since version 1: (table, column, definition), added in place by an upgrade
ADDED_COLUMNS = (("users", "suspended", "INTEGER NOT NULL DEFAULT 0"), ("items", "extra", "INTEGER NOT NULL DEFAULT 0"))
INDEXES = (
    "ix_objects_image_id ON objects (image_id)",
    "ix_items_done ON items (done_count, id)",
    "ix_items_started ON items ((done_count - extra)) WHERE done_count > 0",  # open started items: key below K
    "ix_leases_item_id ON leases (item_id)",
    "ix_leases_user_id ON leases (user_id)",
    "ix_leases_expires_at ON leases (expires_at)",
    "ix_submissions_item_id ON submissions (item_id)",
    "ix_submissions_user_id ON submissions (user_id)",
    "ix_sessions_user_id ON sessions (user_id)",
    "ix_login_failures_name ON login_failures (name, at)",
    "ix_login_failures_address ON login_failures (address, at)",
    "ix_login_failures_at ON login_failures (at)",
)
# PostgreSQL 14+: statistics on the key of ix_items_started, without which the planner guesses a third of
# the items for its range and scans them all instead
PG_STATISTICS = "st_items_started ON (done_count - extra) FROM items"
# columns of annotation ids, BIGINT since version 3 (COCO's crowd annotations have ids above 2³¹), widened
# in place on PostgreSQL (SQLite's INTEGER holds 64 bits already)
BIGINT_COLUMNS = (("objects", "id"), ("gold_answers", "ann_id"))


def _table_names(engine: Engine) -> set[str]:
    try:
        return set(inspect(engine).get_table_names())
    except OperationalError as exc:
        raise CocoTasksError(f"cannot open the database ({exc.orig})") from None


def init_schema(engine: Engine, annotators_per_item: int = DEFAULT_ANNOTATORS_PER_ITEM) -> str:
    """Create the schema or bring an older one up to date; returns ``"created"`` or ``"up to date"``."""
    fresh = "settings" not in _table_names(engine)
    version = SCHEMA_VERSION if fresh else schema_version(engine)
    if version > SCHEMA_VERSION:
        raise CocoTasksError(
            f"the database has schema version {version}, newer than this cocotasks ({SCHEMA_VERSION})"
        )
    serial = "SERIAL" if is_postgres(engine) else "INTEGER"
    missing = [] if fresh else _missing_columns(engine)
    with write_tx(engine) as conn:
        for statement in TABLES.values():  # IF NOT EXISTS: adds any table a newer schema introduced
            conn.exec_driver_sql(statement.format(serial=serial))
        for table, column, definition in missing:
            conn.exec_driver_sql(f"ALTER TABLE {table} ADD COLUMN {column} {definition}")
        for index in INDEXES:
            conn.exec_driver_sql(f"CREATE INDEX IF NOT EXISTS {index}")
        if is_postgres(engine) and version < 3:
            for table, column in BIGINT_COLUMNS:
                conn.exec_driver_sql(f"ALTER TABLE {table} ALTER COLUMN {column} TYPE BIGINT")
        if is_postgres(engine) and engine.dialect.server_version_info >= (14,):
            conn.exec_driver_sql(f"CREATE STATISTICS IF NOT EXISTS {PG_STATISTICS}")
            conn.exec_driver_sql("ANALYZE items")
        set_setting(conn, "schema_version", str(SCHEMA_VERSION))
        if fresh:
            set_setting(conn, "annotators_per_item", str(annotators_per_item))
        recount_open_items(conn, int(setting(conn, "annotators_per_item", str(DEFAULT_ANNOTATORS_PER_ITEM))))
    return "created" if fresh else "up to date"


def _missing_columns(engine: Engine) -> list[tuple[str, str, str]]:
    inspector = inspect(engine)
    return [(t, c, d) for t, c, d in ADDED_COLUMNS if c not in {col["name"] for col in inspector.get_columns(t)}]


def set_setting(conn: Connection, key: str, value: str) -> None:
    """Store a campaign setting (this process's :func:`current_setting` sees it at once)."""
    _recent.written += 1
    if not run(conn, 'UPDATE settings SET value = :v WHERE "key" = :k', {"k": key, "v": value}):
        run(conn, 'INSERT INTO settings ("key", value) VALUES (:k, :v)', {"k": key, "v": value})


def schema_version(engine: Engine) -> int:
    """The schema version recorded in the database (0 when there is none)."""
    with read_tx(engine) as conn:
        value = setting(conn, "schema_version", "0")
    return int(value)


def check_schema(engine: Engine) -> None:
    """Fail with a clear message unless the database was initialised by this version's ``init``."""
    names = _table_names(engine)
    if "settings" not in names:
        raise CocoTasksError("the database is not initialised: run `cocotasks annotate init --db URL` first")
    version = schema_version(engine)
    if version != SCHEMA_VERSION or not set(TABLES) <= names:
        raise CocoTasksError(
            f"the database has schema version {version}, this cocotasks needs {SCHEMA_VERSION}: "
            "run `cocotasks annotate init --db URL` to upgrade it"
        )


def check_writable(engine: Engine) -> None:
    """Fail with a clear message unless the campaign database takes a write (a server needs that)."""
    try:
        with write_tx(engine) as conn:
            conn.execute(sql("""UPDATE settings SET value = value WHERE "key" = 'schema_version'"""))
    except (OperationalError, InternalError) as exc:
        reason = str(exc.orig).strip().splitlines()[0]
        raise CocoTasksError(f"the database cannot be written ({reason}): a server needs it writable") from None


def setting(conn: Connection, key: str, default: str) -> str:
    """A campaign setting stored in the database."""
    value = scalar(conn, 'SELECT value FROM settings WHERE "key" = :k', {"k": key})
    return default if value is None else value


SETTINGS_MAX_AGE_SECONDS = 2.0


class _RecentSettings:
    """Each database's settings as this process last read them (all at once), and when."""

    def __init__(self) -> None:
        self.read: weakref.WeakKeyDictionary[Engine, tuple[float, int, dict[str, str]]] = weakref.WeakKeyDictionary()
        # per engine: (monotonic time, ``written`` then, the settings)
        self.written = 0  # set_setting calls in this process: a copy older than the last one is stale


_recent = _RecentSettings()


def current_setting(conn: Connection, key: str, default: str) -> str:
    """A campaign setting, as :func:`setting` reads it, from a copy of the settings table that this process
    read at most :data:`SETTINGS_MAX_AGE_SECONDS` ago and before none of its own changes: the hot path
    (gold rate, adaptive redundancy) reads no settings per request, and a running server follows a
    setting changed by another process (the CLI) within that time.
    """
    now = time.monotonic()
    copy = _recent.read.get(conn.engine)
    if copy is None or now - copy[0] > SETTINGS_MAX_AGE_SECONDS or copy[1] != _recent.written:
        written = _recent.written
        copy = now, written, dict(rows(conn, 'SELECT "key", value FROM settings'))
        _recent.read[conn.engine] = copy
    return copy[2].get(key, default)
