"""The unsaved choice survives in Chromium (1280×720 and 400×800) until the server acknowledged it: over a
reload, a lost session (401 → login → the same job) and a database that cannot be written (503)."""

from __future__ import annotations

import pytest
from playwright.sync_api import expect
from sqlalchemy import event

from cocotasks.annotate.request import CAMPAIGN_KEY
from tests.annotate.conftest import PASSWORD
from tests.annotate.page.actions import leased, open_job, shot, submissions

pytestmark = [pytest.mark.browser, pytest.mark.slow]

DRAFTS = "Object.keys(sessionStorage).filter(k => k.startsWith('cocotasks:draft:'))"


def _choose_two(page) -> list[int]:
    rows = page.locator("#object-list li")
    rows.nth(0).click()
    rows.nth(2).click()
    expect(page.locator("#object-list li.selected")).to_have_count(2)
    return sorted(int(rows.nth(i).get_attribute("data-ann")) for i in (0, 2))


def test_a_reload_keeps_the_unsaved_choice(live_server, store, page, viewport, artefacts):
    open_job(page, live_server, "alice")
    chosen = _choose_two(page)
    job = leased(store)
    assert page.evaluate(DRAFTS) == [f"cocotasks:draft:{job[0]}:{job[1]}"]
    page.reload()
    page.wait_for_selector(".shapes g.object polygon")
    expect(page.locator(".shapes g.object.selected")).to_have_count(2)
    expect(page.locator("#message")).to_contain_text("unsaved choice is back")
    shot(page, artefacts, viewport, "draft_restored")
    page.keyboard.press("Enter")
    expect(page.locator("#progress-text")).to_contain_text("1 done")
    assert submissions(store) == [(*job, chosen, 0)]
    assert page.evaluate(DRAFTS) == []  # acknowledged: forgotten


def test_a_lost_session_logs_in_again_and_returns_to_the_same_job(live_server, store, page, viewport, artefacts):
    open_job(page, live_server, "alice")
    chosen = _choose_two(page)
    job = leased(store)
    page.context.clear_cookies()  # the session is gone (expired, revoked, or the cookie was lost)
    page.keyboard.press("Enter")
    page.wait_for_url("**/login?next=/")
    shot(page, artefacts, viewport, "session_lost_login")
    assert submissions(store) == []
    page.fill("input[name=name]", "alice")
    page.fill("input[name=password]", PASSWORD)
    page.click("button[type=submit]")
    page.wait_for_selector(".shapes g.object.selected")
    page.locator("#policy").evaluate("d => d.close()")  # a new session's first job shows the policy
    expect(page.locator(".shapes g.object.selected")).to_have_count(2)
    expect(page.locator("#message")).to_contain_text("unsaved choice is back")
    assert leased(store) == job
    page.keyboard.press("Enter")
    expect(page.locator("#progress-text")).to_contain_text("1 done")
    assert submissions(store) == [(*job, chosen, 0)]
    assert page.evaluate(DRAFTS) == []


def test_a_lost_session_on_a_review_page_comes_back_to_it(live_server, store, page, viewport):
    open_job(page, live_server, "alice")
    chosen = _choose_two(page)
    task, image = leased(store)
    page.keyboard.press("Enter")
    expect(page.locator("#progress-text")).to_contain_text("1 done")
    page.goto(live_server + f"/review/{task}/{image}")
    page.wait_for_selector(".shapes g.object.selected")
    third = int(page.locator("#object-list li").nth(1).get_attribute("data-ann"))
    page.locator("#object-list li").nth(1).click()  # a third object, not yet saved
    page.context.clear_cookies()
    page.keyboard.press("Enter")
    page.wait_for_url(f"**/login?next=/review/{task}/{image}")
    page.fill("input[name=name]", "alice")
    page.fill("input[name=password]", PASSWORD)
    page.click("button[type=submit]")
    page.wait_for_url(f"**/review/{task}/{image}")
    expect(page.locator(".shapes g.object.selected")).to_have_count(3)
    page.keyboard.press("Enter")
    page.wait_for_url("**/jobs")
    assert submissions(store) == [(task, image, sorted([*chosen, third]), 0)]


def test_a_database_that_cannot_be_written_keeps_the_choice_for_a_retry(
    live_server, app, store, page, viewport, artefacts
):
    open_job(page, live_server, "alice")
    chosen = _choose_two(page)
    job = leased(store)
    engine = app.extensions[CAMPAIGN_KEY].engine

    def read_only(dbapi_connection, _record) -> None:
        dbapi_connection.execute("PRAGMA query_only = ON")

    event.listen(engine, "connect", read_only)
    engine.dispose()  # the server's pooled connections reconnect read-only
    page.keyboard.press("Enter")
    message = page.locator("#message")
    expect(message).to_contain_text("database is unavailable")
    expect(message).to_contain_text("kept in this browser")
    expect(page.locator(".shapes g.object.selected")).to_have_count(2)
    shot(page, artefacts, viewport, "database_unavailable")
    assert submissions(store) == []
    assert page.evaluate(DRAFTS) == [f"cocotasks:draft:{job[0]}:{job[1]}"]

    event.remove(engine, "connect", read_only)
    engine.dispose()  # writable again
    page.keyboard.press("Enter")  # the retry
    expect(page.locator("#progress-text")).to_contain_text("1 done")
    assert submissions(store) == [(*job, chosen, 0)]
    assert page.evaluate(DRAFTS) == []
