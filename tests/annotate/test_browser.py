"""A real browser (Debian's headless Chromium): log in, click masks, submit with the keyboard, check the database."""

from __future__ import annotations

import re

import pytest
from sqlalchemy import text

from tests.annotate.conftest import CHROMIUM, CHROMIUM_ARGS, PASSWORD
from tests.annotate.page.actions import leased, submissions

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian's chromium is not installed (apt-get install chromium)"),
]


def _objects(store, image_id: int) -> list[tuple[int, int]]:
    with store.engine.connect() as conn:
        return conn.execute(
            text("SELECT id, iscrowd FROM objects WHERE image_id = :i ORDER BY id"), {"i": image_id}
        ).all()


def test_annotate_in_a_real_browser(live_server, store, artefacts):
    from playwright.sync_api import expect, sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(live_server + "/")
            assert "/login" in page.url
            page.fill("input[name=name]", "alice")
            page.fill("input[name=password]", PASSWORD)
            page.click("button[type=submit]")
            page.wait_for_selector(".shapes g.object polygon")
            expect(page.locator("#policy")).to_be_visible()  # shown on the session's first job
            page.keyboard.press("Escape")
            expect(page.locator("#policy")).to_be_hidden()
            task, image_id = leased(store)
            objects = _objects(store, image_id)
            selectable = [a for a, crowd in objects if not crowd]
            crowd = [a for a, c in objects if c]
            assert page.locator(".shapes g.object").count() == len(selectable)
            assert page.locator(f'.crowds g.crowd[data-ann="{crowd[0]}"]').count() == 1

            split = page.locator(f'.shapes g[data-ann="{selectable[1]}"] polygon')
            assert split.count() == 2  # one object in two segments
            split.first.hover()
            expect(page.locator(f'.shapes g[data-ann="{selectable[1]}"]')).to_have_class(re.compile(r".*\bhover\b"))
            split.first.click()
            page.locator(f'.shapes g[data-ann="{selectable[0]}"] polygon').click()
            expect(page.locator(".shapes g.object.selected")).to_have_count(2)
            page.locator(f'.shapes g[data-ann="{selectable[2]}"] polygon').click()
            page.keyboard.press("u")  # undo the third click
            expect(page.locator(".shapes g.object.selected")).to_have_count(2)
            page.click("#policy-toggle")
            expect(page.locator("#policy")).to_be_visible()
            page.screenshot(path=str(artefacts / "annotate.png"))
            print(f"screenshot: {artefacts / 'annotate.png'}")
            page.keyboard.press("Escape")

            page.keyboard.press("Enter")
            page.wait_for_function("n => document.querySelectorAll('.shapes g.object.selected').length === n", arg=0)
            assert submissions(store) == [(task, image_id, sorted(selectable[:2]), 0)]

            next_task, next_image = leased(store)
            first = [a for a, c in _objects(store, next_image) if not c][0]
            page.keyboard.press("Enter")  # nothing selected: refused with a hint, nothing sent
            expect(page.locator("#message")).to_contain_text("None suitable")
            page.keyboard.press("j")
            page.keyboard.press(" ")
            expect(page.locator(f'.shapes g[data-ann="{first}"]')).to_have_class(
                re.compile(r"\bselected\b.*|.*\bselected\b")
            )
            page.keyboard.press("Enter")
            page.wait_for_function("n => document.querySelectorAll('.shapes g.object.selected').length === n", arg=0)
            page.keyboard.press("n")  # the third job: none suitable
            expect(page.locator("#progress-text")).to_contain_text("3 done")
            rows = submissions(store)
            assert rows[1] == (next_task, next_image, [first], 0)
            assert rows[2][2:] == ([], 1)

            page.goto(live_server + f"/review/{task}/{image_id}")
            page.wait_for_selector(".shapes g.object.selected")
            expect(page.locator(".shapes g.object.selected")).to_have_count(2)
            page.keyboard.press("n")  # clears the choice and asks; the second N submits
            page.keyboard.press("n")
            page.wait_for_url("**/jobs")
            assert submissions(store)[0] == (task, image_id, [], 1)
            page.screenshot(path=str(artefacts / "jobs.png"))
        finally:
            browser.close()
