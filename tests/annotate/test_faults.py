"""Faults that heal: the throttle's burst, a database found read-only, a write lock held past the request's wait."""

from __future__ import annotations

import sqlite3
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import pytest
from sqlalchemy import event

from cocotasks.annotate import auth
from cocotasks.annotate.accounts import authenticate
from cocotasks.annotate.app import create_app
from cocotasks.annotate.request import CAMPAIGN_KEY
from cocotasks.annotate.throttle import MAX_FAILURES
from tests.annotate.conftest import Browser

BURST = 40


def _burst_of_wrong_passwords(app, monkeypatch) -> tuple[list[int], int]:
    """40 wrong passwords for alice sent at once (40 threads): their statuses and how many were checked."""
    checked, lock = [0], threading.Lock()

    def counted(engine, name, password):
        with lock:
            checked[0] += 1
        time.sleep(0.01)  # a password hash's time, so that the burst overlaps
        return authenticate(engine, name, password)

    monkeypatch.setattr(auth, "authenticate", counted)
    browsers = [Browser(app.test_client()) for _ in range(BURST)]
    tokens = [b.page_token("/login") for b in browsers]
    start = threading.Barrier(BURST)

    def attempt(n: int) -> int:
        start.wait()
        data = {"name": "alice", "password": "wrong", "csrf_token": tokens[n]}
        return browsers[n].client.post("/login", data=data).status_code

    with ThreadPoolExecutor(BURST) as pool:
        statuses = list(pool.map(attempt, range(BURST)))
    return statuses, checked[0]


def test_a_burst_of_wrong_passwords_is_checked_at_most_the_limit_on_sqlite(app, monkeypatch):
    statuses, checked = _burst_of_wrong_passwords(app, monkeypatch)
    assert checked == MAX_FAILURES  # not 16-17 as when the limit was read before the failure was counted
    assert sorted(statuses) == [401] * MAX_FAILURES + [429] * (BURST - MAX_FAILURES)


@pytest.mark.postgres
def test_a_burst_of_wrong_passwords_is_checked_at_most_the_limit_on_postgres(pg_app, monkeypatch):
    statuses, checked = _burst_of_wrong_passwords(pg_app, monkeypatch)
    assert checked == MAX_FAILURES
    assert sorted(statuses) == [401] * MAX_FAILURES + [429] * (BURST - MAX_FAILURES)


def test_connections_that_found_the_database_read_only_are_discarded_and_serving_resumes(app, browser):
    engine = app.extensions[CAMPAIGN_KEY].engine
    alice = browser("alice")
    read_only = [True]

    @event.listens_for(engine, "connect")
    def _opened_while_read_only(dbapi_connection, _record) -> None:
        if read_only[0]:
            dbapi_connection.execute("PRAGMA query_only = ON")  # writes fail: "attempt to write a readonly database"

    engine.dispose()  # every connection from now on is opened while the database is read-only
    for _ in range(3):
        response = alice.post_json("/api/next")
        assert response.status_code == 503 and response.get_json() == {"error": "database unavailable"}
        assert int(response.headers["Retry-After"]) >= 1
    read_only[0] = False  # writable again: no restart, the next request is served
    assert alice.post_json("/api/next").status_code == 200


def test_a_held_write_lock_costs_one_bounded_wait_per_request_then_503(store, tmp_path):
    app = create_app({"DATABASE_URL": str(tmp_path / "campaign.db"), "SECRET_KEY": "k",
                      "INSTANCE_PATH": str(tmp_path / "instance"), "DB_WAIT_SECONDS": 0.5})
    browsers = [Browser(app.test_client()) for _ in range(4)]
    for b, name in zip(browsers, ["alice", "bob", "alice", "bob"], strict=True):
        assert b.login(name).status_code == 302
    other = sqlite3.connect(tmp_path / "campaign.db", isolation_level=None)
    other.execute("BEGIN IMMEDIATE")  # another process holds SQLite's write lock
    try:
        def timed(b: Browser) -> tuple[int, str | None, float]:
            began = time.monotonic()
            response = b.post_json("/api/next")
            return response.status_code, response.headers.get("Retry-After"), time.monotonic() - began

        began = time.monotonic()
        with ThreadPoolExecutor(4) as pool:
            answers = list(pool.map(timed, browsers))
        elapsed = time.monotonic() - began
    finally:
        other.execute("ROLLBACK")
        other.close()
    assert [(status, retry) for status, retry, _ in answers] == [(503, "1")] * 4
    assert all(0.4 <= took < 2.0 for *_, took in answers)  # each its own 0.5 s, never one behind another
    assert elapsed < 2.5
    assert browsers[0].post_json("/api/next").status_code == 200  # the lock gone, served at once
