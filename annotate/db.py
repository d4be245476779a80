"""The campaign database: SQLAlchemy engines for SQLite (WAL) and PostgreSQL, transactions, one bounded wait,
and the campaign's settings (a key-value table every part reads).

Everything goes through SQLAlchemy's pool (``pool_pre_ping``) and ``conn.execute``; nothing else of
the package touches a driver. A connection that finds its database read-only or gone is discarded
(see :func:`_discard_when_unusable`), so the server serves again as soon as the database does.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import math
import time
import weakref
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

from sqlalchemy import (
    Connection,
    Engine,
    RootTransaction,
    TextClause,
    TextualSelect,
    column,
    create_engine,
    event,
    text,
)
from sqlalchemy.engine import ExceptionContext
from sqlalchemy.exc import ArgumentError

from cocotasks.io.errors import CocoTasksError
from cocotasks.qualification import QualificationRule

MAX_ID = 2**63 - 1  # the largest integer a database column holds (SQLite INTEGER, PostgreSQL BIGINT)
DEFAULT_WAIT_SECONDS = 5.0  # the longest a request waits for a lock or a pooled connection, then 503
# SQLite's messages and PostgreSQL's SQLSTATE codes for a database that cannot be written or reached
UNUSABLE_SQLITE = ("readonly database", "disk i/o error", "unable to open database")
UNUSABLE_SQLSTATES = ("25006", "57P01", "57P02", "57P03")  # read-only transaction, admin/crash shutdown

BUSY_MS = "cocotasks_busy_ms"  # in a pooled SQLite connection's info: its busy_timeout now
WAIT_OPTION = "cocotasks_wait_seconds"  # the engine's execution option holding its wait
Params = Mapping[str, Any] | None
T = TypeVar("T")

# when the current request's wait for the database ends (time.monotonic()); None: outside a request
_deadline: contextvars.ContextVar[float | None] = contextvars.ContextVar("cocotasks_db_deadline", default=None)
# set by write_tx only while it begins its transaction (SQLite: BEGIN IMMEDIATE rather than DEFERRED)
_beginning_write: contextvars.ContextVar[bool] = contextvars.ContextVar("cocotasks_beginning_write", default=False)


def is_id(value: object) -> bool:
    """Whether ``value`` is an integer id a database can hold (0 to 2⁶³ - 1; not a bool)."""
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= MAX_ID


@functools.lru_cache(maxsize=256)
def sql(statement: str, columns: int = 0) -> TextClause | TextualSelect:
    """A parsed SQL statement, made once per text.

    ``columns``: how many columns its rows have (statements of every request): SQLAlchemy then keeps the layout of
    its rows with the compiled statement (columns matched by position, named as the database names them) instead
    of reading it from every cursor.
    """
    clause = text(statement)
    return clause.columns(*(column(f"_{n}") for n in range(columns))) if columns else clause


def database_url(value: str) -> str:
    """Turn a ``--db`` value into an SQLAlchemy URL: a plain path means an SQLite file."""
    if "://" not in value:
        return f"sqlite:///{Path(value).expanduser().resolve()}"
    if value.startswith(("postgresql://", "postgres://")):
        return "postgresql+psycopg://" + value.split("://", 1)[1]
    return value


def make_engine(url: str, wait_seconds: float = DEFAULT_WAIT_SECONDS) -> Engine:
    """An engine for ``url`` whose lock and pool waits end after ``wait_seconds`` (then ``OperationalError``)."""
    url = database_url(url)
    wait_ms = max(1, int(wait_seconds * 1000))
    try:
        if url.startswith("sqlite"):
            engine = create_engine(
                url,
                connect_args={"check_same_thread": False},
                pool_size=16,
                max_overflow=16,
                pool_timeout=wait_seconds,
                execution_options={WAIT_OPTION: wait_seconds},
            )  # no pre-ping: a file's connection does not go stale; one that finds it unusable is discarded
            _configure_sqlite(engine, wait_ms)
        else:
            engine = create_engine(
                url,
                connect_args={
                    # lock waits end with the wait; a statement psycopg prepared (after 5 runs) keeps one plan,
                    # rather than a custom plan made afresh on every run (0.6-0.9 ms for the queue's candidates)
                    "options": f"-c lock_timeout={wait_ms} -c plan_cache_mode=force_generic_plan",
                    "connect_timeout": math.ceil(wait_seconds),
                },
                pool_size=10,
                max_overflow=20,
                pool_timeout=wait_seconds,
                pool_pre_ping=True,
                execution_options={WAIT_OPTION: wait_seconds},
            )
    except (ArgumentError, ImportError) as exc:
        raise CocoTasksError(f"--db {url}: cannot use this database URL ({exc})") from None
    event.listen(engine, "handle_error", _discard_when_unusable)
    return engine


def wait_seconds(engine: Engine) -> float:
    """The longest one request waits for ``engine``'s locks (see :func:`make_engine`)."""
    return engine.get_execution_options()[WAIT_OPTION]


def _configure_sqlite(engine: Engine, wait_ms: int) -> None:
    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection, record) -> None:
        dbapi_connection.isolation_level = None  # SQLAlchemy's recipe: the begin event below issues BEGIN
        cursor = dbapi_connection.cursor()
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute("PRAGMA synchronous=NORMAL")
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.execute(f"PRAGMA busy_timeout={wait_ms}")
        cursor.close()
        record.info[BUSY_MS] = wait_ms

    @event.listens_for(engine, "begin")
    def _on_begin(conn: Connection) -> None:
        if not _beginning_write.get():
            conn.exec_driver_sql("BEGIN DEFERRED")
            return
        deadline = _deadline.get()
        # what is left of this request's one wait, set on the connection only when it differs by a tenth of the
        # wait from what is set (a request's first write: never; a write after a long wait: lowered; the next
        # request's: back to the whole wait)
        want_ms = wait_ms if deadline is None else max(1, min(wait_ms, int((deadline - time.monotonic()) * 1000)))
        info = conn.connection.info
        if abs(info.get(BUSY_MS, 0) - want_ms) > wait_ms / 10:
            conn.exec_driver_sql(f"PRAGMA busy_timeout = {want_ms}")
            info[BUSY_MS] = want_ms
        conn.exec_driver_sql("BEGIN IMMEDIATE")


def _discard_when_unusable(context: ExceptionContext) -> None:
    """A connection that found its database read-only, gone or shut down is treated as lost: SQLAlchemy discards
    it and every pooled connection made before it, so later requests connect afresh (no restart needed)."""
    orig = context.original_exception
    if context.engine is None or context.is_disconnect:
        return
    if context.engine.dialect.name == "sqlite":
        context.is_disconnect = any(m in str(orig).lower() for m in UNUSABLE_SQLITE)
    else:
        context.is_disconnect = getattr(orig, "sqlstate", None) in UNUSABLE_SQLSTATES


def start_deadline(engine: Engine) -> contextvars.Token:
    """From now until :func:`end_deadline` (one request), waits for SQLite's write lock add up to
    :func:`wait_seconds` at most (PostgreSQL's ``lock_timeout`` bounds each lock wait)."""
    return _deadline.set(time.monotonic() + wait_seconds(engine))


def end_deadline(token: contextvars.Token) -> None:
    """End what :func:`start_deadline` began."""
    _deadline.reset(token)


def is_postgres(engine: Engine) -> bool:
    """Whether ``engine`` talks to PostgreSQL (row locks) rather than SQLite (serialised writes)."""
    return engine.dialect.name == "postgresql"


def refresh_statistics(engine: Engine, tables: Sequence[str]) -> None:
    """Have PostgreSQL's planner count ``tables`` afresh (``ANALYZE``), after writes that changed them wholesale:
    with the counts of an empty table it plans the queue's statements for a few rows and scans every item
    (35 ms a lease at 50,400 items, 1 ms once counted). SQLite's plans do not depend on counts: nothing to do."""
    if is_postgres(engine):
        with write_tx(engine) as conn:
            run(conn, f"ANALYZE {', '.join(tables)}")


@contextlib.contextmanager
def write_tx(engine: Engine) -> Iterator[Connection]:
    """A write transaction on a connection of its own (see :func:`begin_write`)."""
    with engine.connect() as conn, begin_write(conn):
        yield conn


def begin_write(conn: Connection) -> RootTransaction:
    """Begin a write transaction on ``conn``: ``BEGIN IMMEDIATE`` on SQLite (writers wait in SQLite's busy
    handler, up to the request's deadline), an ordinary one (plus row locks, ``lock_timeout``) on PostgreSQL."""
    token = _beginning_write.set(True)
    try:
        return conn.begin()
    finally:
        _beginning_write.reset(token)


@contextlib.contextmanager
def read_tx(engine: Engine) -> Iterator[Connection]:
    """A read-only transaction (a consistent snapshot on both databases)."""
    with engine.connect() as conn, conn.begin():
        yield conn


def rows(conn: Connection, statement: str, params: Params = None, columns: int = 0) -> list[tuple]:
    """Every row of one statement (``:name`` binds; ``columns``: see :func:`sql`)."""
    return list(conn.execute(sql(statement, columns), params))


def first(conn: Connection, statement: str, params: Params = None, columns: int = 0) -> tuple | None:
    """The first row of one statement, or None."""
    return conn.execute(sql(statement, columns), params).first()


def scalar(conn: Connection, statement: str, params: Params = None, columns: int = 0) -> Any:
    """The first column of the first row of one statement, or None."""
    return conn.execute(sql(statement, columns), params).scalar()


def run(conn: Connection, statement: str, params: Params = None) -> int:
    """Run one statement that returns no rows; the count of rows it changed."""
    return conn.execute(sql(statement), params).rowcount


def chained(conn: Connection, before: Sequence[str], statement: str, params: Params = None, columns: int = 0
            ) -> list[tuple]:
    """The rows of ``statement`` after the ``before`` statements (writes that return nothing), all with ``params``,
    in ``conn``'s transaction: on PostgreSQL one round trip (``before`` as data-modifying ``WITH`` clauses),
    on SQLite one after another.

    On PostgreSQL they all see the snapshot the statement began with: none may read what another writes, nor
    touch the rows another changes (the callers keep them to disjoint rows or tables).
    """
    if not is_postgres(conn.engine):
        for earlier in before:
            run(conn, earlier, params)
        return rows(conn, statement, params, columns)
    clauses = ", ".join(f"w{n} AS ({earlier})" for n, earlier in enumerate(before))
    return rows(conn, f"WITH {clauses} {statement}" if before else statement, params, columns)


def lock_item(conn: Connection, item_id: int, skip_locked: bool) -> bool:
    """Lock the item's row on PostgreSQL (SQLite's write transaction is already exclusive).

    With ``skip_locked``, a row another transaction holds is passed over: False. The lock is a statement
    of its own: under READ COMMITTED the statements after it take a fresh snapshot, so they count what the
    lock's previous holder committed (one ``SELECT ... FOR UPDATE`` with the counts would see them stale).
    """
    if not is_postgres(conn.engine):
        return True
    suffix = " FOR UPDATE SKIP LOCKED" if skip_locked else " FOR UPDATE"
    return first(conn, "SELECT id FROM items WHERE id = :i" + suffix, {"i": item_id}, columns=1) is not None


def set_setting(conn: Connection, key: str, value: str) -> None:
    """Store a campaign setting (this process's :func:`current_setting` sees it at once)."""
    copies_changed()
    if not run(conn, 'UPDATE settings SET value = :v WHERE "key" = :k', {"k": key, "v": value}):
        run(conn, 'INSERT INTO settings ("key", value) VALUES (:k, :v)', {"k": key, "v": value})


def set_given(conn: Connection, **values: object) -> None:
    """Store each setting given (not None): ints as written, floats by ``repr`` (read back exactly)."""
    for key, value in values.items():
        if value is not None:
            set_setting(conn, key, repr(value) if isinstance(value, float) else str(value))


def setting(conn: Connection, key: str, default: str) -> str:
    """A campaign setting stored in the database."""
    value = scalar(conn, 'SELECT value FROM settings WHERE "key" = :k', {"k": key})
    return default if value is None else value


COPY_MAX_AGE_SECONDS = 2.0  # how stale a process's copy (see recent_copy) may get


class _RecentCopies:
    """What this process last read of each database's rarely changed rows (per engine and name), and when."""

    def __init__(self) -> None:
        self.read: weakref.WeakKeyDictionary[Engine, dict[str, tuple[float, int, Any]]] = weakref.WeakKeyDictionary()
        # per engine and name: (monotonic time, ``written`` then, the copy)
        self.written = 0  # this process's writes of what copies hold: a copy older than the last one is stale


_recent = _RecentCopies()


def recent_copy(conn: Connection, name: str, read: Callable[[Connection], T]) -> T:
    """``read(conn)`` from this process's copy ``name``, read at most :data:`COPY_MAX_AGE_SECONDS` ago and before
    none of this process's own changes (see :func:`copies_changed`): the hot path reads such rows (the settings,
    the stop rule's model) in no statement, and a running server follows a change made by another process (the
    CLI, another server) within that time."""
    now = time.monotonic()
    copies = _recent.read.setdefault(conn.engine, {})
    copy = copies.get(name)
    if copy is None or now - copy[0] > COPY_MAX_AGE_SECONDS or copy[1] != _recent.written:
        copy = now, _recent.written, read(conn)
        copies[name] = copy
    return copy[2]


def copies_changed() -> None:
    """This process changed rows that :func:`recent_copy` keeps: its copies are read afresh."""
    _recent.written += 1


def _all_settings(conn: Connection) -> dict[str, str]:
    return dict(rows(conn, 'SELECT "key", value FROM settings', columns=2))


def current_setting(conn: Connection, key: str, default: str) -> str:
    """A campaign setting, as :func:`setting` reads it, from this process's recent copy of the settings table
    (see :func:`recent_copy`): the gold rate, adaptive redundancy and qualification cost no statement."""
    return recent_copy(conn, "settings", _all_settings).get(key, default)


DEFAULT_ANNOTATORS_PER_ITEM = 5  # K, when init is not told


def stored_annotators_per_item(conn: Connection) -> int:
    """K as ``init`` stored it (:data:`DEFAULT_ANNOTATORS_PER_ITEM` for a campaign from before the setting)."""
    return int(setting(conn, "annotators_per_item", str(DEFAULT_ANNOTATORS_PER_ITEM)))


DEFAULT_PASS_SCORE = 0.8  # qualification's P (see cocotasks.annotate.qualification)


def qualification_rule(conn: Connection) -> QualificationRule | None:
    """The campaign's rule (None: no qualification), from the recent copy of the settings (no statement)."""
    jobs = int(current_setting(conn, "qualification_jobs", "0"))
    pass_score = float(current_setting(conn, "qualification_pass", repr(DEFAULT_PASS_SCORE)))
    return QualificationRule(jobs, pass_score) if jobs else None
