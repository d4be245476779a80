"""The campaign database: engines for SQLite (WAL) and PostgreSQL, parsed statements, transactions."""

from __future__ import annotations

import contextlib
import contextvars
import functools
import math
import os
import re
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from sqlalchemy import Connection, Engine, TextClause, create_engine, event, text
from sqlalchemy.exc import ArgumentError, DBAPIError, DisconnectionError

try:
    import fcntl
except ImportError:  # not POSIX: only the threads of a process queue (see _SqliteWriters)
    fcntl = None

from cocotasks.io.errors import CocoTasksError

MAX_ID = 2**63 - 1  # the largest integer a database column holds (SQLite INTEGER, PostgreSQL BIGINT)


def is_id(value: object) -> bool:
    """Whether ``value`` is an integer id a database can hold (0 to 2⁶³ - 1; not a bool)."""
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= MAX_ID


@functools.lru_cache(maxsize=256)
def sql(statement: str) -> TextClause:
    """A parsed SQL statement, made once per text (parsing bind parameters costs on every request)."""
    return text(statement)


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
                url,
                connect_args={"timeout": 30, "check_same_thread": False},
                pool_size=16,
                max_overflow=16,
                pool_use_lifo=True,
            )
            _configure_sqlite(engine)
        else:
            engine = create_engine(url, pool_size=10, max_overflow=20)
            _ping_when_idle(engine)
    except (ArgumentError, ImportError) as exc:
        raise CocoTasksError(f"--db {url}: cannot use this database URL ({exc})") from None
    event.listen(engine, "engine_disposed", _drop_parked)
    event.listen(engine, "handle_error", _drop_parked_on_disconnect)
    return engine


PING_AFTER_IDLE_SECONDS = 10.0


def _ping_when_idle(engine: Engine) -> None:
    """Check a pooled PostgreSQL connection before handing it out, but only when it may have died unseen:
    broken by an earlier error, or unused for :data:`PING_AFTER_IDLE_SECONDS` (a restarted or idle-killed
    server). A connection used a moment ago goes out unchecked, sparing a round trip per request (SQLAlchemy's
    ``pool_pre_ping`` pings every time); one that fails is replaced by a fresh one, as a failed ping is.
    """

    @event.listens_for(engine, "checkin")
    def _on_checkin(_dbapi_connection, record) -> None:
        record.info["idle_since"] = record.info.pop(PARKED_SINCE, None) or time.monotonic()

    @event.listens_for(engine, "checkout")
    def _on_checkout(dbapi_connection, record, _proxy) -> None:
        if dbapi_connection.closed or dbapi_connection.broken:
            raise DisconnectionError("the connection broke")
        if time.monotonic() - record.info.get("idle_since", math.inf) < PING_AFTER_IDLE_SECONDS:
            return
        try:
            engine.dialect.do_ping(dbapi_connection)
        except engine.dialect.loaded_dbapi.Error as exc:
            raise DisconnectionError(f"the connection did not answer a ping ({exc})") from exc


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
        run(conn, "BEGIN IMMEDIATE" if _beginning_write.get() else "BEGIN DEFERRED")


# set by write_tx only while it begins its transaction (setting an execution option costs two calls a request)
_beginning_write: contextvars.ContextVar[bool] = contextvars.ContextVar("cocotasks_beginning_write", default=False)


def is_postgres(engine: Engine) -> bool:
    """Whether ``engine`` talks to PostgreSQL (row locks) rather than SQLite (serialised writes)."""
    return engine.dialect.name == "postgresql"


class _SqliteWriters:
    """The line that SQLite's writers of one database wait in, across threads and processes.

    SQLite makes a writer that finds the database locked poll it with sleeps (1, 2, 5, 10 ms, ...), so two
    gunicorn workers writing at once lose milliseconds each time; here they queue instead: the threads of
    a process on a lock, then one of them per process on an exclusive ``flock`` of ``<database>-writer``,
    which the kernel hands on the moment its holder lets go. The file is opened once per process (after a
    fork, afresh: a lock shared with the parent would not exclude it); where it cannot be, only the threads queue.
    """

    def __init__(self, database: str) -> None:
        self.path = Path(f"{database}-writer") if database and database != ":memory:" else None
        self.threads = threading.Lock()
        self.fd: int | None = None
        self.pid = 0

    @contextlib.contextmanager
    def turn(self) -> Iterator[None]:
        """Wait for this writer's turn and hold it until the block ends."""
        with self.threads:
            fd = self._file()
            if fd is None:
                yield
                return
            fcntl.flock(fd, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(fd, fcntl.LOCK_UN)

    def _file(self) -> int | None:
        if self.pid != os.getpid():
            self.pid, self.fd = os.getpid(), None
            if self.path is not None and fcntl is not None:
                with contextlib.suppress(OSError):
                    self.fd = os.open(self.path, os.O_RDONLY | os.O_CREAT | os.O_CLOEXEC, 0o644)
        return self.fd


_sqlite_writers: dict[str, _SqliteWriters] = {}


class Held:
    """One connection that every transaction of a unit of work (an HTTP request) uses in turn, taken at the
    first and given back at :func:`release`: one per request, not per transaction."""

    def __init__(self, engine: Engine) -> None:
        self.engine = engine
        self.conn: Connection | None = None


_held: contextvars.ContextVar[Held | None] = contextvars.ContextVar("cocotasks_held_connection", default=None)
PARKED_SINCE = "cocotasks_parked_since"  # in a parked connection's pool record: since when (time.monotonic())


def hold(engine: Engine) -> contextvars.Token:
    """From now on (in this thread or task) transactions on ``engine`` share one connection; see :func:`release`."""
    return _held.set(Held(engine))


def release(token: contextvars.Token) -> None:
    """End what :func:`hold` began: the shared connection (if one was taken) is parked for the next unit of work."""
    held = _held.get()
    _held.reset(token)
    if held is not None and held.conn is not None:
        _park(held.engine, held.conn)


def _parked(engine: Engine) -> list[Connection]:
    """The engine's parked connections: held ones that their unit of work gave back, still checked out of the
    pool, so that the next :func:`hold` skips a checkout and a check-in (about 60 µs of CPU a request, more than
    its statements cost on SQLite). Last in, first out; at most as many as were ever held at once."""
    return vars(engine).setdefault("cocotasks_parked", [])


def _park(engine: Engine, conn: Connection) -> None:
    """Park ``conn`` unless it is unusable or a transaction is open on it, even one the driver began unseen by
    SQLAlchemy: that one goes back to the pool, whose reset on return rolls it back (parking skips the reset)."""
    if conn.closed or conn.invalidated or conn.in_transaction() or _driver_in_transaction(conn):
        conn.close()
        return
    conn.connection.info[PARKED_SINCE] = time.monotonic()
    _parked(engine).append(conn)


def _driver_in_transaction(conn: Connection) -> bool:
    """Whether the DBAPI connection under ``conn`` has a transaction open (sqlite3's flag, libpq's status)."""
    driver = conn.connection.driver_connection
    if is_postgres(conn.engine):
        from psycopg.pq import TransactionStatus  # (psycopg is there whenever a PostgreSQL engine is)

        return driver.info.transaction_status != TransactionStatus.IDLE
    return driver.in_transaction


def _unpark(engine: Engine) -> Connection:
    """A parked connection of ``engine``, or a new one from the pool. One parked for longer than
    :data:`PING_AFTER_IDLE_SECONDS` goes back to the pool as idle since it was parked, and is checked out
    again as the pool hands out any connection idle that long (on PostgreSQL: pinged)."""
    parked = _parked(engine)
    while parked:
        try:
            conn = parked.pop()
        except IndexError:  # another thread took the last one
            break
        if time.monotonic() - conn.connection.info[PARKED_SINCE] < PING_AFTER_IDLE_SECONDS:
            del conn.connection.info[PARKED_SINCE]
            return conn
        conn.close()
    return engine.connect()


def _drop_parked(engine: Engine) -> None:
    """After ``engine.dispose()``, or a connection found lost: no parked connection from before is used again
    (each is closed now; after a server restart they are all dead, and a request that writes first cannot retry)."""
    parked = _parked(engine)
    while parked:
        with contextlib.suppress(IndexError):
            parked.pop().invalidate()


def _drop_parked_on_disconnect(context: Any) -> None:
    """SQLAlchemy saw a lost connection (and so refreshes its pool): the parked connections go too."""
    if context.is_disconnect:
        _drop_parked(context.engine)


@contextlib.contextmanager
def _connection(engine: Engine) -> Iterator[Connection]:
    """The held connection when there is one for ``engine`` and no transaction is open on it, else a new one."""
    held = _held.get()
    if held is None or held.engine is not engine:
        with engine.connect() as conn:
            yield conn
        return
    if held.conn is None or held.conn.invalidated or held.conn.closed:
        if held.conn is not None:
            held.conn.close()
        held.conn = _unpark(engine)
    if held.conn.in_transaction():  # a transaction inside another: its own connection, as without holding
        with engine.connect() as conn:
            yield conn
        return
    try:
        yield held.conn
    finally:
        if held.conn.in_transaction():  # one that ``execute`` began by itself ends as closing would end it
            held.conn.rollback()


@contextlib.contextmanager
def write_tx(engine: Engine) -> Iterator[Connection]:
    """A write transaction: ``BEGIN IMMEDIATE`` on SQLite, an ordinary one (plus row locks) on PostgreSQL.

    On SQLite, writers (threads and processes) first wait in line (see :class:`_SqliteWriters`): SQLite
    itself would make them poll the busy database with sleeps, which costs far more time than waiting in line.
    """
    with contextlib.ExitStack() as stack:
        if engine.dialect.name == "sqlite":
            database = engine.url.database or ""
            writers = _sqlite_writers.get(database) or _sqlite_writers.setdefault(database, _SqliteWriters(database))
            stack.enter_context(writers.turn())
        conn = stack.enter_context(_connection(engine))
        token = _beginning_write.set(True)
        try:
            transaction = conn.begin()
        finally:
            _beginning_write.reset(token)  # a transaction begun inside this one (its own connection) may be a read
        with transaction:
            yield conn


@contextlib.contextmanager
def read_tx(engine: Engine) -> Iterator[Connection]:
    """A read-only transaction (a consistent snapshot on both databases)."""
    with _connection(engine) as conn, conn.begin():
        yield conn


@contextlib.contextmanager
def read_one(engine: Engine) -> Iterator[Connection]:
    """A connection for one read statement, outside a transaction (one statement sees one snapshot anyway),
    sparing BEGIN and COMMIT: autocommit on PostgreSQL (their round trips); on SQLite a statement run with
    :func:`first` or :func:`rows` autocommits (``conn.execute`` would open a read transaction).
    """
    with _connection(engine) as conn:
        if not is_postgres(engine):
            yield conn
            return
        driver = conn.connection.driver_connection
        driver.autocommit = True  # psycopg's own switch: back off before the connection's next transaction
        try:
            yield conn
        finally:
            if not driver.closed:  # (a lost connection refuses the switch; it is not used again)
                driver.autocommit = False


def read_first(engine: Engine, statement: str, params: Params = ()) -> tuple | None:
    """The first row of one read statement (see :func:`read_one`), asked again on a fresh connection when
    the pooled one turns out to have died unseen (a restarted server, a killed backend).

    This is the check a ping at checkout makes, made by the statement itself: a request's first
    statement (its session lookup) goes this way, so the connection it holds afterwards is a live one.
    """
    for retry in (False, True):
        with read_one(engine) as conn:
            try:
                return first(conn, statement, params)
            except DBAPIError:
                if retry or not _lost(conn):
                    raise
                conn.invalidate()
                _drop_parked(engine)
    raise AssertionError("unreachable")


def _lost(conn: Connection) -> bool:
    """Whether the PostgreSQL connection under ``conn`` is gone (SQLite's never is)."""
    driver = conn.connection.driver_connection
    return is_postgres(conn.engine) and (driver.closed or driver.broken)


Params = Mapping[str, Any] | tuple  # a statement's bind values by name (``()``: none)
_BIND = re.compile(r"(?<![:\w]):(\w+)")


@functools.lru_cache(maxsize=256)
def _pyformat(statement: str) -> str:
    """``:name`` binds as psycopg's ``%(name)s`` (a literal ``%`` doubled)."""
    return _BIND.sub(r"%(\1)s", statement.replace("%", "%%"))


def _driver_execute(conn: Connection, statement: str, params: Params) -> Any:
    """Run ``statement`` (``:name`` binds) on the connection's DBAPI connection; its cursor, valid until the
    connection's next statement (callers fetch at once).

    DBAPI errors come out as SQLAlchemy's (``IntegrityError``, ``OperationalError``, ...), as from ``execute``.
    """
    dialect = conn.dialect
    try:
        if dialect.name == "sqlite":
            return conn.connection.driver_connection.execute(statement, params)
        return _pg_cursor(conn).execute(_pyformat(statement), params)
    except dialect.loaded_dbapi.Error as exc:
        raise DBAPIError.instance(statement, params, exc, dialect.loaded_dbapi.Error, dialect=dialect) from None


def _pg_cursor(conn: Connection) -> Any:
    """The one psycopg cursor of the connection under ``conn``, made at its first statement and kept with it in
    the pool: psycopg's ``connection.execute`` makes a cursor per statement, which costs 15-40 µs of CPU more."""
    pooled = conn.connection
    driver = pooled.driver_connection
    cursor = pooled.info.get("cursor")
    if cursor is None or cursor.connection is not driver or cursor.closed:
        cursor = pooled.info["cursor"] = driver.cursor()
    return cursor


def rows(conn: Connection, statement: str, params: Params = ()) -> list[tuple]:
    """Every row of one statement, as tuples, run on the driver inside ``conn``'s transaction.

    The hot path's statements go this way: SQLAlchemy's ``execute`` costs about 60 µs a statement in
    Python, the driver about 5 (benchmarks/bench_annotate.py).
    """
    return _driver_execute(conn, statement, params).fetchall()


def first(conn: Connection, statement: str, params: Params = ()) -> tuple | None:
    """The first row of one statement (see :func:`rows`), or None."""
    return _driver_execute(conn, statement, params).fetchone()


def scalar(conn: Connection, statement: str, params: Params = ()) -> Any:
    """The first column of the first row of one statement (see :func:`rows`), or None."""
    row = _driver_execute(conn, statement, params).fetchone()
    return None if row is None else row[0]


def run(conn: Connection, statement: str, params: Params = ()) -> int:
    """Run one statement that returns no rows (see :func:`rows`); the count of rows it changed."""
    return _driver_execute(conn, statement, params).rowcount


def chained(conn: Connection, before: Sequence[str], statement: str, params: Params = ()) -> list[tuple]:
    """The rows of ``statement`` after the ``before`` statements (writes that return nothing), all with ``params``,
    in ``conn``'s transaction: on PostgreSQL one round trip (``before`` as data-modifying ``WITH`` clauses),
    on SQLite one after another.

    On PostgreSQL they all see the snapshot the statement began with: none may read what another writes, nor
    touch the rows another changes (the callers keep them to disjoint rows or tables).
    """
    if not is_postgres(conn.engine):
        for earlier in before:
            run(conn, earlier, params)
        return rows(conn, statement, params)
    clauses = ", ".join(f"w{n} AS ({earlier})" for n, earlier in enumerate(before))
    return rows(conn, f"WITH {clauses} {statement}" if before else statement, params)


def lock_item(conn: Connection, item_id: int, skip_locked: bool) -> bool:
    """Lock the item's row on PostgreSQL (SQLite's write transaction is already exclusive).

    With ``skip_locked``, a row another transaction holds is passed over: False. The lock is a statement
    of its own: under READ COMMITTED the statements after it take a fresh snapshot, so they count what the
    lock's previous holder committed (one ``SELECT ... FOR UPDATE`` with the counts would see them stale).
    """
    if not is_postgres(conn.engine):
        return True
    suffix = " FOR UPDATE SKIP LOCKED" if skip_locked else " FOR UPDATE"
    return first(conn, "SELECT id FROM items WHERE id = :i" + suffix, {"i": item_id}) is not None
