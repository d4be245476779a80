"""The annotation workflow in Chromium at 1280×720 and 400×800: the policy dialog, the layout, the policy's
rule said when it matters, asking before "None suitable", the saved message, login, favicon, admin page."""

from __future__ import annotations

import re

import orjson
import pytest
from playwright.sync_api import expect
from sqlalchemy import text

from tests.annotate.conftest import PASSWORD
from tests.annotate.page.actions import login, open_job, shot
from tests.annotate.page.conftest import KITE_IMAGE

pytestmark = pytest.mark.browser


def _submissions(store) -> list[tuple[int, list[int], int]]:
    with store.engine.connect() as conn:
        rows = conn.execute(
            text("SELECT i.image_id, s.selected, s.none_suitable FROM submissions s JOIN items i ON i.id = s.item_id")
        ).all()
    return [(image, orjson.loads(selected), none) for image, selected, none in rows]


def _box(page, selector: str) -> dict:
    return page.locator(selector).bounding_box()


def test_policy_dialog_centred_once_per_session(live_server, page, viewport, artefacts):
    login(page, live_server, "alice")
    dialog = page.locator("#policy")
    expect(dialog).to_be_visible()  # the session's first job
    expect(dialog).to_contain_text("Never people or animals")
    box = _box(page, "#policy")
    assert box["x"] + box["width"] / 2 == pytest.approx(viewport["width"] / 2, abs=1.5)
    assert box["y"] + box["height"] / 2 == pytest.approx(viewport["height"] / 2, abs=1.5)
    assert box["y"] >= 0 and box["y"] + box["height"] <= viewport["height"]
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


def test_layout_side_by_side_or_stacked_and_the_list_scrolls(kite_server, page, viewport, artefacts):
    open_job(page, kite_server, "ann")
    expect(page.locator("#object-list li")).to_have_count(22)
    svg, panel = _box(page, "#canvas"), _box(page, ".panel")
    width = viewport["width"]
    if width < 700:  # the image on top at full width, the panel below
        assert svg["width"] >= width - 20 and svg["height"] == pytest.approx(svg["width"] * 428 / 640, abs=1)
        assert panel["y"] >= svg["y"] + svg["height"]
        assert panel["width"] >= width - 20
    else:
        assert panel["x"] + panel["width"] <= svg["x"]
        assert svg["width"] > 800 and svg["height"] > 500
        # the page itself does not scroll: the object list does
        assert page.evaluate("document.documentElement.scrollHeight") <= viewport["height"]
    assert page.evaluate("document.documentElement.scrollWidth") <= width
    scroll = page.evaluate(
        "(() => { const l = document.getElementById('object-list'); "
        "return [l.scrollHeight, l.clientHeight, getComputedStyle(l).overflowY]; })()"
    )
    assert scroll[0] > scroll[1] and scroll[2] == "auto"
    page.keyboard.press("k")  # K from no focus goes to the last row, which scrolls into view
    expect(page.locator("#object-list li:last-child")).to_have_class(re.compile(r"\bfocus\b"))
    last = _box(page, "#object-list li:last-child")
    listed = _box(page, "#object-list")
    assert listed["y"] <= last["y"] and last["y"] + last["height"] <= listed["y"] + listed["height"] + 1
    shot(page, artefacts, viewport, "kite_field")


def test_people_or_animals_chosen_get_a_soft_warning_and_are_recorded(
    kite_server, kite_store, kite_objects, page, viewport, artefacts
):
    open_job(page, kite_server, "ann")
    person = next(a["id"] for a in kite_objects if a["category_id"] == 1 and not a["iscrowd"])
    kite = next(a["id"] for a in kite_objects if a["category_id"] == 38)
    number = [a["id"] for a in kite_objects if not a["iscrowd"]].index(person) + 1
    warning = page.locator("#warning")
    page.click(f'#object-list li[data-ann="{kite}"]')
    expect(warning).to_be_hidden()
    page.click(f'#object-list li[data-ann="{person}"]')
    expect(warning).to_be_visible()
    expect(warning).to_contain_text("never people or animals")
    expect(warning).to_contain_text(f"{number} (person)")
    shot(page, artefacts, viewport, "person_warning")
    page.keyboard.press("Enter")  # still possible, and stored as given
    expect(page.locator("#progress-text")).to_contain_text("1 done")
    assert _submissions(kite_store) == [(KITE_IMAGE, sorted([kite, person]), 0)]
    expect(warning).to_be_hidden()  # the next job starts clean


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
    assert _submissions(store) == []  # nothing sent yet
    page.keyboard.press("u")
    expect(page.locator(".shapes g.object.selected")).to_have_count(2)
    assert _submissions(store) == []
    page.click("#none")  # the button asks the same way
    expect(page.locator("#object-list li.selected")).to_have_count(0)
    page.click("#none")
    expect(page.locator("#progress-text")).to_contain_text("1 done")
    assert [(s[1], s[2]) for s in _submissions(store)] == [([], 1)]
    page.keyboard.press("n")  # nothing selected on the next job: N submits at once
    expect(page.locator("#progress-text")).to_contain_text("2 done")


def test_saved_in_a_success_style_and_cleared_on_the_next_job(live_server, page, viewport, artefacts):
    open_job(page, live_server, "alice")
    held = []
    page.route("**/api/next", lambda route: held.append(route))  # the next job waits for the test
    page.locator("#object-list li").first.click()
    page.keyboard.press("Enter")
    message = page.locator("#message")
    expect(message).to_have_text("Saved.")
    expect(message).to_have_class(re.compile(r"\bok\b"))
    colour = page.evaluate("getComputedStyle(document.getElementById('message')).color")
    assert colour == "rgb(10, 92, 42)"  # green, not the error red
    shot(page, artefacts, viewport, "saved")
    held[0].continue_()
    expect(page.locator("#progress-text")).to_contain_text("1 done")
    expect(message).to_have_text("")
    expect(message).not_to_have_class(re.compile(r"\bok\b"))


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
        box = table.bounding_box()
        assert box["x"] >= 0 and box["x"] + box["width"] <= viewport["width"]
        assert table.evaluate("t => t.scrollWidth <= t.clientWidth")  # no column hidden behind a scroll bar
