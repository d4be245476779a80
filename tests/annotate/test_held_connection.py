"""One pooled connection per request (:func:`hold`): one checkout, and each transaction on it as on a fresh one."""

from __future__ import annotations

import pytest
from sqlalchemy import event
from sqlalchemy.exc import IntegrityError

from cocotasks.annotate.context import STORE_KEY
from cocotasks.annotate.db import hold, make_engine, read_one, read_tx, release, scalar, sql, write_tx
from cocotasks.annotate.schema import init_schema


def test_a_request_checks_out_one_connection_for_its_session_lookup_and_its_transaction(app, browser):
    alice = browser("alice")
    checkouts = []
    event.listen(app.extensions[STORE_KEY].engine, "checkout", lambda *_: checkouts.append(1))
    assert alice.post_json("/api/next").status_code == 200
    assert len(checkouts) == 1  # without holding: one for the session lookup, one for the lease


def test_transactions_on_a_held_connection_start_clean(tmp_path):
    engine = make_engine(str(tmp_path / "c.db"))
    init_schema(engine)
    token = hold(engine)
    try:
        with write_tx(engine) as conn:
            held = conn
            assert conn.get_execution_options()["write"] is True
        with read_tx(engine) as conn:  # a read after the write: BEGIN DEFERRED, not IMMEDIATE
            assert conn is held and conn.get_execution_options()["write"] is False
            with write_tx(engine) as inner:  # a transaction inside another gets its own connection
                assert inner is not held
        with read_one(engine) as conn:
            conn.execute(sql("SELECT 1"))  # execute opens a transaction by itself: it ends with the block
        assert not held.in_transaction()
    finally:
        release(token)
    assert held.closed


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
