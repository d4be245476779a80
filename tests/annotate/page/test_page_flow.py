"""The annotation workflow in Chromium at 1280×720 and 400×800: the policy dialog, asking before
"None suitable", the saved message, login, favicon, the admin page."""

from __future__ import annotations

import re

import pytest
from playwright.sync_api import expect

from tests.annotate.conftest import PASSWORD
from tests.annotate.page.actions import box, login, open_job, shot, submissions

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def test_policy_dialog_centred_once_per_session(live_server, page, viewport, artefacts):
    login(page, live_server, "alice")
    dialog = page.locator("#policy")
    expect(dialog).to_be_visible()  # the session's first job
    expect(dialog).to_contain_text("Never people or animals")
    frame = box(page, "#policy")
    assert frame["x"] + frame["width"] / 2 == pytest.approx(viewport["width"] / 2, abs=1.5)
    assert frame["y"] + frame["height"] / 2 == pytest.approx(viewport["height"] / 2, abs=1.5)
    assert frame["y"] >= 0 and frame["y"] + frame["height"] <= viewport["height"]
    shot(page, artefacts, viewport, "policy")
    page.keyboard.press("Escape")
    expect(dialog).to_be_hidden()
    page.keyboard.press("p")
    expect(dialog).to_be_visible()
    page.keyboard.press("p")
    expect(dialog).to_be_hidden()
    page.click("#policy-toggle")
    expect(dialog).to_be_visible()
    page.click("#policy button")
    expect(dialog).to_be_hidden()
    page.reload()  # the same session: not shown again
    page.wait_for_selector(".shapes g.object polygon")
    expect(dialog).to_be_hidden()


def test_none_suitable_asks_first_and_undo_restores(live_server, store, page, viewport, artefacts):
    open_job(page, live_server, "alice")
    rows = page.locator("#object-list li")
    rows.nth(0).click()
    rows.nth(2).click()
    expect(page.locator("#object-list li.selected")).to_have_count(2)
    page.keyboard.press("n")
    expect(page.locator("#object-list li.selected")).to_have_count(0)
    expect(page.locator("#message")).to_contain_text("Press N again")
    expect(page.locator("#message")).to_have_class(re.compile(r"\bask\b"))
    shot(page, artefacts, viewport, "none_asks")
    assert submissions(store) == []  # nothing sent yet
    page.keyboard.press("u")
    expect(page.locator(".shapes g.object.selected")).to_have_count(2)
    assert submissions(store) == []
    page.click("#none")  # the button asks the same way
    expect(page.locator("#object-list li.selected")).to_have_count(0)
    page.click("#none")
    expect(page.locator("#progress-text")).to_contain_text("1 done")
    assert [s[2:] for s in submissions(store)] == [([], 1)]
    page.keyboard.press("n")  # nothing selected on the next job: N submits at once
    expect(page.locator("#progress-text")).to_contain_text("2 done")


def test_saved_in_a_success_style_on_the_next_job_until_the_first_choice(live_server, page, viewport, artefacts):
    open_job(page, live_server, "alice")
    page.locator("#object-list li").first.click()
    page.keyboard.press("Enter")
    message = page.locator("#message")
    expect(page.locator("#progress-text")).to_contain_text("1 done")  # the next job, from the submit's answer
    expect(message).to_have_text("Saved.")
    expect(message).to_have_class(re.compile(r"\bok\b"))
    colour = page.evaluate("getComputedStyle(document.getElementById('message')).color")
    assert colour == "rgb(10, 92, 42)"  # green, not the error red
    shot(page, artefacts, viewport, "saved")
    page.locator("#object-list li").first.click()
    expect(message).to_have_text("")
    expect(message).not_to_have_class(re.compile(r"\bok\b"))


def test_a_job_is_one_request_after_the_first(live_server, page, viewport, store):
    """After the first job (/api/next), each submit's answer brings the next job: no /api/next per job."""
    calls = []
    page.on("request", lambda request: calls.append(request.url.rsplit("/", 1)[-1]) if "/api/" in request.url
            else None)
    open_job(page, live_server, "alice")
    for done in (1, 2):
        page.locator("#object-list li").first.click()
        page.keyboard.press("Enter")
        expect(page.locator("#progress-text")).to_contain_text(f"{done} done")
    assert calls == ["next", "submit", "submit"]
    assert len(submissions(store)) == 2


def test_failed_login_keeps_the_name_and_favicon(live_server, page, viewport, artefacts):
    page.goto(live_server + "/login")
    page.fill("input[name=name]", "alice")
    page.fill("input[name=password]", "wrong")
    page.click("button[type=submit]")
    expect(page.locator(".flash")).to_contain_text("Wrong name or password")
    expect(page.locator("input[name=name]")).to_have_value("alice")
    expect(page.locator("input[name=password]")).to_be_focused()
    shot(page, artefacts, viewport, "login_failed")
    page.fill("input[name=password]", PASSWORD)
    page.keyboard.press("Enter")
    page.wait_for_selector(".shapes g.object polygon")
    icon = page.locator("link[rel=icon]").get_attribute("href")
    response = page.request.get(live_server + icon)
    assert response.status == 200 and response.headers["content-type"].startswith("image/svg+xml")
    assert response.text().startswith("<svg")


def test_admin_page_fits_the_window(live_server, page, viewport, artefacts):
    login(page, live_server, "root")
    page.goto(live_server + "/admin/")
    expect(page.locator("h1")).to_have_text("Campaign")
    shot(page, artefacts, viewport, "admin")
    assert page.evaluate("document.documentElement.scrollWidth") <= viewport["width"]
    for table in page.locator("table").all():
        frame = table.bounding_box()
        assert frame["x"] >= 0 and frame["x"] + frame["width"] <= viewport["width"]
        assert table.evaluate("t => t.scrollWidth <= t.clientWidth")  # no column hidden behind a scroll bar
