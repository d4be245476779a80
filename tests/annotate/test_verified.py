"""Signed values checked once per process: a remembered cookie or CSRF token never lets anything else through."""

from __future__ import annotations

from cocotasks.annotate import verified
from cocotasks.annotate.suspension import set_suspended


def test_a_remembered_csrf_token_passes_only_with_its_own_session(browser):
    alice, bob = browser("alice"), browser("bob")
    assert alice.post_json("/api/next").status_code == 200  # alice's token is now remembered
    assert alice.post_json("/api/next").status_code == 200  # and passes the short way
    stolen = bob.client.post("/api/next", json={}, headers={"X-CSRFToken": alice.token})
    assert stolen.status_code == 400 and stolen.get_json()["error"].startswith("CSRF check failed")
    tampered = alice.client.post("/api/next", json={}, headers={"X-CSRFToken": alice.token[:-2] + "xx"})
    assert tampered.status_code == 400
    assert bob.post_json("/api/next").status_code == 200


def test_a_remembered_session_cookie_still_ends_when_its_user_is_suspended(browser, store):
    alice = browser("alice")
    assert alice.post_json("/api/next").status_code == 200
    assert alice.post_json("/api/next").status_code == 200  # the cookie is remembered
    set_suspended(store.engine, "alice", True)
    assert alice.post_json("/api/next").status_code == 401


def test_the_memo_keeps_only_unchangeable_values_and_honours_the_age_limit():
    verified.remember("k", "plain", {"sid": "s", "policy_shown": True}, signed_at=1000.0)
    verified.remember("k", "flashes", {"_flashes": [("message", "hi")]}, signed_at=1000.0)
    assert verified.recall("k", "plain", None) == {"sid": "s", "policy_shown": True}
    assert verified.recall("k", "flashes", None) is None  # a list: flash() would change it in place
    assert verified.recall("other key", "plain", None) is None
    assert verified.recall("k", "plain", max_age=60) is None  # signed long ago (t = 1000 s)
