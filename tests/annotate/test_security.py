"""A campaign that holds against its annotators: votes under one's own lease, sessions that end, throttled logins."""

from __future__ import annotations

import io

import pytest
from sqlalchemy import text

from cocotasks.annotate.accounts import add_annotators, authenticate, revoke_sessions
from cocotasks.annotate.app import create_app
from cocotasks.annotate.db import write_tx
from cocotasks.annotate.sessions import session_user, start_session
from cocotasks.annotate.submissions import submit
from cocotasks.annotate.throttle import (
    MAX_FAILURES,
    MAX_FAILURES_SHARED,
    WINDOW_SECONDS,
    claim_login_attempt,
    record_failed_login,
)
from cocotasks.cli import main
from tests.annotate.conftest import PASSWORD, Browser, lease


def _payload(task: int, image: int) -> dict:
    return {"task": task, "image_id": image, "selected": [], "none": True}


def _submissions(store) -> int:
    with store.engine.connect() as conn:
        return conn.execute(text("SELECT COUNT(*) FROM submissions")).scalar()


def test_a_vote_needs_the_voters_own_live_lease(browser, store):
    alice, bob = browser("alice"), browser("bob")
    job = alice.next_job()
    mine = (job["task"]["number"], job["image"]["id"])
    with store.engine.connect() as conn:
        never_leased = tuple(
            conn.execute(
                text("SELECT task, image_id FROM items WHERE NOT (task = :t AND image_id = :i) LIMIT 1"),
                {"t": mine[0], "i": mine[1]},
            ).one()
        )
    for key in (never_leased, mine):  # an item nobody leased to bob, and alice's item
        response = bob.post_json("/api/submit", _payload(*key))
        assert response.status_code == 409 and "not leased to you" in response.get_json()["error"]
    assert _submissions(store) == 0
    assert alice.post_json("/api/submit", _payload(*mine)).status_code == 200  # under her lease
    edit = {**_payload(*mine), "selected": [o["id"] for o in job["objects"] if not o["crowd"]][:1], "none": False}
    assert alice.post_json("/api/submit", edit).status_code == 200  # her lease is gone: an edit of her own vote
    assert _submissions(store) == 1


def test_an_expired_lease_is_refused_and_goes_back_to_the_queue(store):
    alice, bob = add_annotators(store.engine, 2, prefix="late")
    now = 1_000_000.0
    item = lease(store, alice.id, now=now)
    later = now + store.lease_seconds + 1
    assert lease(store, bob.id, now=later) == item  # the queue gave the place to bob
    with pytest.raises(Exception, match="not leased to you"):
        submit(store, alice.id, item.task, item.image_id, [], True, now=later)
    assert submit(store, bob.id, item.task, item.image_id, [], True, now=later)["none"] is True


def _cookie(b: Browser) -> str:
    return b.client.get_cookie("session").value


def _replay(b: Browser, cookie: str):
    b.client.set_cookie("session", cookie)
    return b.client.post("/api/next", json={}, headers={"X-CSRFToken": b.token})


def test_logout_ends_the_session_on_the_server(browser):
    alice = browser("alice")
    saved = _cookie(alice)
    assert _replay(alice, saved).status_code == 200
    assert alice.client.post("/logout", data={"csrf_token": alice.token}).status_code == 302
    response = _replay(alice, saved)  # the cookie saved before logout no longer gets jobs
    assert response.status_code == 401 and response.get_json()["error"] == "session expired"
    assert alice.client.get("/jobs").status_code == 302


def test_a_password_change_and_a_revocation_end_every_session(browser, store, capsys, monkeypatch, tmp_path):
    laptop, phone = browser("alice"), browser("alice")
    saved = _cookie(laptop), _cookie(phone)
    monkeypatch.setattr("sys.stdin", io.StringIO("a brand new password\n"))
    main(["annotate", "set-password", "--db", str(tmp_path / "campaign.db"), "alice", "--password-stdin"])
    assert "sessions have ended" in capsys.readouterr().out
    assert _replay(laptop, saved[0]).status_code == 401 and _replay(phone, saved[1]).status_code == 401
    assert browser().login("alice").status_code == 401  # the old password is gone
    again = browser()
    assert again.login("alice", "a brand new password").status_code == 302
    bob = browser("bob")
    with write_tx(store.engine) as conn:  # what suspension calls
        assert revoke_sessions(conn, authenticate(store.engine, "bob", PASSWORD).id) == 1
    assert bob.post_json("/api/next").status_code == 401
    assert again.post_json("/api/next").status_code == 200


def test_sessions_end_after_idle_time_and_after_their_lifetime(store):
    alice = authenticate(store.engine, "alice", PASSWORD)
    idle, life = store.session_idle_seconds, store.session_lifetime_seconds
    assert (idle, life) == (8 * 3600, 24 * 3600)
    t0 = 1_000_000.0
    token = start_session(store.engine, alice.id, idle, life, now=t0)
    assert session_user(store.engine, token, idle, life, now=t0 + idle - 1) == alice  # in use: idle clock starts again
    assert session_user(store.engine, token, idle, life, now=t0 + 2 * idle - 2) == alice
    assert session_user(store.engine, token, idle, life, now=t0 + 2 * idle - 2 + idle) is None  # idle for 8 h
    kept = start_session(store.engine, alice.id, idle, life, now=t0)
    for hour in range(1, 24):
        assert session_user(store.engine, kept, idle, life, now=t0 + hour * 3600) == alice
    assert session_user(store.engine, kept, idle, life, now=t0 + life) is None  # used every hour, still over after 24 h
    assert session_user(store.engine, "no such token", idle, life, now=t0) is None


def test_the_cookie_is_secure_when_served_over_tls(tmp_path, store, monkeypatch):
    monkeypatch.setenv("COCOTASKS_SECURE_COOKIES", "1")
    app = create_app({"DATABASE_URL": str(tmp_path / "campaign.db"), "SECRET_KEY": "k", "INSTANCE_PATH": str(tmp_path)})
    b = Browser(app.test_client())
    token = b.page_token("/login")
    response = b.client.post("/login", data={"name": "alice", "password": PASSWORD, "csrf_token": token})
    assert "Secure" in response.headers["Set-Cookie"] and "HttpOnly" in response.headers["Set-Cookie"]


def _attempt(b: Browser, name: str, password: str, address: str, forwarded: str | None = None):
    token = b.page_token("/login")
    headers = {"X-Forwarded-For": forwarded} if forwarded else {}
    return b.client.post(
        "/login",
        data={"name": name, "password": password, "csrf_token": token},
        environ_base={"REMOTE_ADDR": address},
        headers=headers,
    )


def test_ten_failures_of_one_account_from_one_address_lock_it_there_for_fifteen_minutes(browser, store):
    b = browser()
    for _ in range(MAX_FAILURES):
        assert _attempt(b, "alice", "wrong password", "10.0.0.1").status_code == 401
    locked = _attempt(b, "alice", PASSWORD, "10.0.0.1")  # the right password, too late
    assert locked.status_code == 429 and 0 < int(locked.headers["Retry-After"]) <= WINDOW_SECONDS
    assert _attempt(b, "bob", PASSWORD, "10.0.0.1").status_code == 302  # the lab's next annotator, same address
    assert claim_login_attempt(store.engine, "alice", "10.9.9.9") is None  # alice from elsewhere
    with store.engine.begin() as conn:  # 15 minutes later
        conn.execute(text("UPDATE login_failures SET at = at - :w"), {"w": WINDOW_SECONDS})
    assert _attempt(browser(), "alice", PASSWORD, "10.0.0.1").status_code == 302


def test_one_address_and_one_account_each_have_a_higher_ceiling(browser, store):
    for n in range(MAX_FAILURES_SHARED - 1):  # a lab behind one address, each annotator under their own limit
        record_failed_login(store.engine, f"annotator{n % 30}", "10.0.0.7")
        record_failed_login(store.engine, "alice", f"10.1.{n // 200}.{n % 200}")  # alice guessed at from many addresses
    b = browser()
    assert _attempt(b, "bob", PASSWORD, "10.0.0.7").status_code == 302
    assert _attempt(b, "alice", PASSWORD, "10.2.0.1").status_code == 302  # success forgets alice's failures
    for n in range(MAX_FAILURES_SHARED - 1):
        record_failed_login(store.engine, "alice", f"10.1.{n // 200}.{n % 200}")
    assert _attempt(b, "nobody", "wrong", "10.0.0.7").status_code == 401  # the address's 100th failure
    assert _attempt(b, "bob", PASSWORD, "10.0.0.7").status_code == 429
    assert _attempt(b, "bob", PASSWORD, "10.0.0.8").status_code == 302
    assert _attempt(b, "alice", "wrong", "10.2.0.2").status_code == 401  # the account's 100th failure
    assert _attempt(b, "alice", PASSWORD, "10.2.0.3").status_code == 429


def test_behind_a_proxy_the_forwarded_address_is_throttled(tmp_path, store):
    app = create_app(
        {"DATABASE_URL": str(tmp_path / "campaign.db"), "SECRET_KEY": "k", "INSTANCE_PATH": str(tmp_path),
         "TRUSTED_PROXIES": 1}
    )
    b = Browser(app.test_client())
    for _ in range(MAX_FAILURES):
        assert _attempt(b, "alice", "wrong", "127.0.0.1", forwarded="203.0.113.9").status_code == 401
    assert _attempt(b, "alice", PASSWORD, "127.0.0.1", forwarded="203.0.113.9").status_code == 429
    assert _attempt(b, "alice", PASSWORD, "127.0.0.1", forwarded="203.0.113.10").status_code == 302


def test_a_writing_request_on_an_ended_session_removes_it(browser, store):
    alice = browser("alice")
    with write_tx(store.engine) as conn:  # idle for longer than the idle limit
        conn.execute(text("UPDATE sessions SET last_seen = 0"))
    assert alice.post_json("/api/next").status_code == 401  # a writing request: the lookup is in its transaction
    with write_tx(store.engine) as conn:
        assert conn.execute(text("SELECT count(*) FROM sessions")).scalar_one() == 0
