"""One-statement reads (:func:`read_one`): autocommit on PostgreSQL, never leaking autocommit to later writes."""

from __future__ import annotations

import pytest
from sqlalchemy.exc import IntegrityError

from cocotasks.annotate.db import make_engine, read_one, scalar, sql, write_tx
from cocotasks.annotate.schema import init_schema


def test_a_write_after_a_one_statement_read_is_still_one_transaction(pg_url):
    engine = make_engine(pg_url)
    init_schema(engine)
    with read_one(engine) as conn:
        assert conn.connection.dbapi_connection.autocommit is True
        used = conn.connection.dbapi_connection
        assert conn.execute(sql('SELECT value FROM settings WHERE "key" = :k'), {"k": "schema_version"}).scalar()
    # the pool gives the same connection back: its writes must be one transaction again (the failed
    # second insert takes the first one with it)
    with pytest.raises(IntegrityError), write_tx(engine) as conn:
        assert conn.connection.dbapi_connection is used and used.autocommit is False
        conn.execute(sql("INSERT INTO tasks (number, name, prompt) VALUES (99, 'a', 'b')"))
        conn.execute(sql("INSERT INTO tasks (number, name, prompt) VALUES (99, 'a', 'b')"))
    with read_one(engine) as conn:
        assert conn.execute(sql("SELECT COUNT(*) FROM tasks WHERE number = 99")).scalar() == 0


def test_sqlite_one_statement_reads_leave_no_transaction_open(tmp_path):
    engine = make_engine(str(tmp_path / "c.db"))
    init_schema(engine)
    with read_one(engine) as conn:
        assert scalar(conn, 'SELECT value FROM settings WHERE "key" = :k', {"k": "schema_version"}) == "4"
        assert not conn.connection.dbapi_connection.in_transaction  # autocommitted: no BEGIN, no COMMIT
        assert conn.execute(sql("SELECT COUNT(*) FROM settings")).scalar() > 0
        assert conn.connection.dbapi_connection.in_transaction  # through SQLAlchemy: a read transaction
    with write_tx(engine) as conn:  # the pooled connection takes a write transaction again
        assert conn.connection.dbapi_connection.in_transaction
