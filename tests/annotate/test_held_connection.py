"""One connection per request (:func:`hold`), parked for the next one: no checkout per request, each
transaction on it as on a fresh one, and on PostgreSQL no ping per checkout, yet no request lost to a
connection that died unseen."""

from __future__ import annotations

import sqlite3

import psycopg
import pytest
from sqlalchemy import event
from sqlalchemy.exc import IntegrityError, OperationalError

from cocotasks.annotate import db
from cocotasks.annotate.context import STORE_KEY
from cocotasks.annotate.db import hold, make_engine, read_first, read_one, read_tx, release, scalar, sql, write_tx
from cocotasks.annotate.schema import init_schema


def test_requests_reuse_the_connection_parked_by_the_last_and_check_out_none(app, browser, monkeypatch):
    alice = browser("alice")  # its login parked the connection it held
    checkouts = []
    event.listen(app.extensions[STORE_KEY].engine, "checkout", lambda *_: checkouts.append(1))
    for _ in range(3):
        assert alice.post_json("/api/next").status_code == 200
    assert checkouts == []  # without parking: one a request; without holding: two (session lookup, lease)
    monkeypatch.setattr(db, "PING_AFTER_IDLE_SECONDS", 0.0)  # parked that long: back to the pool, checked out anew
    assert alice.post_json("/api/next").status_code == 200
    assert len(checkouts) == 1


def _write_locked(path: str) -> bool:
    """Whether some connection holds SQLite's write lock on ``path`` (one that began with BEGIN IMMEDIATE)."""
    other = sqlite3.connect(path, timeout=0, isolation_level=None)
    try:
        other.execute("BEGIN IMMEDIATE")
        other.execute("ROLLBACK")
        return False
    except sqlite3.OperationalError:
        return True
    finally:
        other.close()


def test_transactions_on_a_held_connection_start_clean(tmp_path):
    path = str(tmp_path / "c.db")
    engine = make_engine(path)
    init_schema(engine)
    token = hold(engine)
    try:
        with write_tx(engine) as conn:
            held = conn
            assert _write_locked(path)
            with read_tx(engine) as read:  # a read inside the write (its own connection): BEGIN DEFERRED
                assert read is not held and scalar(read, "SELECT 1") == 1
        with read_tx(engine) as conn:  # a read after the write: BEGIN DEFERRED, not IMMEDIATE
            assert conn is held and not _write_locked(path)
            with write_tx(engine) as inner:  # a transaction inside another gets its own connection
                assert inner is not held and _write_locked(path)
        with read_one(engine) as conn:
            conn.execute(sql("SELECT 1"))  # execute opens a transaction by itself: it ends with the block
        assert not held.in_transaction()
    finally:
        release(token)
    token = hold(engine)
    try:
        with read_tx(engine) as conn:  # the next unit of work takes the parked connection
            assert conn is held
    finally:
        release(token)
    engine.dispose()
    assert held.invalidated  # parked ones are not used after a dispose (which reconnects the pool)


def test_a_held_postgres_connection_writes_in_one_transaction_after_an_autocommit_read(pg_url):
    engine = make_engine(pg_url)
    init_schema(engine)
    token = hold(engine)
    try:
        with read_one(engine) as conn:
            assert conn.connection.driver_connection.autocommit is True
            assert scalar(conn, 'SELECT value FROM settings WHERE "key" = :k', {"k": "schema_version"})
        with pytest.raises(IntegrityError), write_tx(engine) as conn:  # the failed insert takes the first along
            assert conn.connection.driver_connection.autocommit is False
            conn.execute(sql("INSERT INTO tasks (number, name, prompt) VALUES (99, 'a', 'b')"))
            conn.execute(sql("INSERT INTO tasks (number, name, prompt) VALUES (99, 'a', 'b')"))
        with read_one(engine) as conn:
            assert scalar(conn, "SELECT COUNT(*) FROM tasks WHERE number = 99") == 0
    finally:
        release(token)


@pytest.mark.parametrize("backend", ["sqlite", "postgres"])
def test_a_connection_the_driver_left_in_a_transaction_is_rolled_back_not_parked(backend, tmp_path, request):
    engine = make_engine(str(tmp_path / "c.db") if backend == "sqlite" else request.getfixturevalue("pg_url"))
    init_schema(engine)
    token = hold(engine)
    try:
        with read_one(engine) as conn:
            driver = conn.connection.driver_connection
        if backend == "postgres":
            driver.autocommit = False  # read_one's switch, left on: psycopg begins with the next statement
        driver.execute("BEGIN" if backend == "sqlite" else "SELECT 1")  # a transaction SQLAlchemy does not see
        assert db._driver_in_transaction(conn)
    finally:
        release(token)
    assert db._parked(engine) == []  # back to the pool, whose reset rolled the transaction back
    token = hold(engine)
    try:
        with read_one(engine) as again:
            assert again.connection.driver_connection is driver and not db._driver_in_transaction(again)
    finally:
        release(token)


def _kill_backends(url: str) -> None:
    """Terminate every server process of the database but this one's (as a server restart would)."""
    with psycopg.connect(url.replace("postgresql+psycopg://", "postgresql://"), autocommit=True) as conn:
        conn.execute("SELECT pg_terminate_backend(pid) FROM pg_stat_activity "
                     "WHERE datname = current_database() AND pid <> pg_backend_pid()")


def test_a_request_whose_pooled_connection_died_unseen_still_finds_its_session(pg_url):
    engine = make_engine(pg_url)
    init_schema(engine)
    with read_one(engine) as conn:  # pooled, just used: handed out again without a ping
        scalar(conn, "SELECT 1")
    _kill_backends(pg_url)
    token = hold(engine)
    try:
        assert read_first(engine, 'SELECT value FROM settings WHERE "key" = :k', {"k": "schema_version"}) == ("4",)
        with write_tx(engine) as conn:  # the request's transaction runs on the fresh connection it now holds
            assert scalar(conn, "SELECT 2") == 2
    finally:
        release(token)


def _read_first_retries(engine) -> None:
    assert read_first(engine, "SELECT 1") == (1,)  # found its connection lost, retried on a fresh one


def _sqlalchemy_sees_it(engine) -> None:
    with pytest.raises(OperationalError), read_tx(engine) as conn:  # this request fails (a 503)
        conn.execute(sql("SELECT 1"))


@pytest.mark.parametrize("find_loss", [_read_first_retries, _sqlalchemy_sees_it])
def test_after_a_lost_connection_no_parked_one_from_before_is_used(pg_url, find_loss):
    engine = make_engine(pg_url)
    init_schema(engine)
    tokens = [hold(engine)]
    with read_tx(engine):
        tokens.append(hold(engine))  # a second request at the same time
        with read_tx(engine):
            pass
    for token in reversed(tokens):
        release(token)  # both connections parked
    _kill_backends(pg_url)  # a restart within seconds of their last use: neither is pinged
    token = hold(engine)
    try:
        find_loss(engine)
    finally:
        release(token)
    token = hold(engine)
    try:
        with write_tx(engine) as conn:  # a login writes first, with no retry: it must not get the other dead one
            assert scalar(conn, "SELECT 2") == 2
    finally:
        release(token)


def _counting_pings(pg_url: str, monkeypatch) -> tuple:
    """An engine on a fresh campaign schema at ``pg_url``, and the list its pings append to."""
    engine = make_engine(pg_url)
    init_schema(engine)
    pings = []
    ping = engine.dialect.do_ping
    monkeypatch.setattr(engine.dialect, "do_ping", lambda c: pings.append(1) or ping(c))
    return engine, pings


def test_a_parked_connection_that_idled_and_died_is_replaced_before_the_next_request_writes(pg_url, monkeypatch):
    engine, pings = _counting_pings(pg_url, monkeypatch)
    token = hold(engine)
    try:
        with write_tx(engine) as conn:
            scalar(conn, "SELECT 1")
    finally:
        release(token)  # parked
    monkeypatch.setattr(db, "PING_AFTER_IDLE_SECONDS", 0.0)
    _kill_backends(pg_url)
    token = hold(engine)
    try:
        with write_tx(engine) as conn:  # no session lookup first to retry on: the checkout's ping found it dead
            assert scalar(conn, "SELECT 2") == 2
    finally:
        release(token)
    assert pings == [1]


def test_a_pooled_connection_is_pinged_only_after_it_idled(pg_url, monkeypatch):
    engine, pings = _counting_pings(pg_url, monkeypatch)
    for _ in range(3):
        with read_tx(engine) as conn:
            conn.execute(sql("SELECT 1"))
    assert pings == []
    monkeypatch.setattr(db, "PING_AFTER_IDLE_SECONDS", 0.0)
    _kill_backends(pg_url)
    with read_tx(engine) as conn:  # the ping found it dead: a fresh connection instead
        assert conn.execute(sql("SELECT 1")).scalar() == 1
    assert pings == [1]
