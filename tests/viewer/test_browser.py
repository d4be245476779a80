"""The viewer in headless Chromium: the filters, keyboard stepping and deep links reach the expected image."""

from __future__ import annotations

import re

import pytest

from cocotasks.viewer.app import create_app
from cocotasks.viewer.viewed_split import ViewedSplit
from tests.annotate.conftest import CHROMIUM, CHROMIUM_ARGS, serve_in_thread

from .conftest import BOTTLE

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian's chromium is not installed (apt-get install chromium)"),
]


def test_filters_keys_and_deep_links_reach_the_expected_image(dataset):
    from playwright.sync_api import expect, sync_playwright

    viewed = ViewedSplit(dataset["annotations"], dataset["images"], "test", dataset["predictions"], dataset["votes"])
    with serve_in_thread(create_app(viewed)) as url, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            errors = []
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.goto(url + "/")
            title = page.locator("#title")
            expect(title).to_have_attribute("data-image", "10")
            expect(page.locator("#position")).to_have_text("1 / 5")
            # the keyboard steps through the list; the chosen object is drawn as selected
            page.keyboard.press("ArrowRight")
            expect(title).to_have_attribute("data-image", "11")
            expect(page.locator("#canvas g.object.selected[data-ann='3']")).to_have_count(1)
            expect(page.locator("#canvas .boxes g.fp rect")).to_have_count(1)
            expect(page.locator("#canvas g.object.missed[data-ann='3']")).to_have_count(1)
            page.keyboard.press("j")
            expect(title).to_have_attribute("data-image", "12")
            # filters: task 2 and the annotators' split, then the model's false positives, then a class
            page.select_option("#f-task", "2")
            expect(title).to_have_text("Task 2: sit comfortably — image 11")
            expect(page.locator("#position")).to_have_text("1 / 2")
            page.select_option("#f-task", "")
            page.select_option("#f-agreement", "split")
            expect(title).to_have_attribute("data-image", "10")
            expect(page.locator("#position")).to_have_text("1 / 1")
            page.select_option("#f-agreement", "")
            page.select_option("#f-outcome", "fp")
            expect(title).to_have_attribute("data-image", "11")
            page.select_option("#f-outcome", "")
            page.select_option("#f-category", str(BOTTLE))
            expect(page.locator("#position")).to_have_text("1 / 2")
            page.keyboard.press("ArrowRight")
            expect(title).to_have_attribute("data-task", "2")
            expect(title).to_have_attribute("data-image", "11")
            # the address bar is a deep link; opening it shows the same task and image
            link = page.url
            assert "task=2" in link and "image=11" in link and f"category={BOTTLE}" in link
            other = browser.new_page()
            other.goto(url + "/?task=1&image=12")
            expect(other.locator("#title")).to_have_text("Task 1: step on something — image 12")
            assert page.evaluate("document.querySelector('#canvas image').getAttribute('href')") == "/image/11"
            # the stage's view tools (overlay.js bindTools): zoom, outline colours, the hovered object alone
            boxes = page.locator("#canvas .boxes g")
            assert boxes.count() >= 1
            for k in range(boxes.count()):
                expect(boxes.nth(k).locator("text")).to_have_text(re.compile(r"^[01]\.\d\d$"))
                assert float(boxes.nth(k).locator("rect").get_attribute("width")) > 0
            page.click("#zoom-in")
            expect(page.locator("#zoom-level")).to_have_text("125 %")
            page.click("#zoom-reset")
            expect(page.locator("#zoom-level")).to_have_text("100 %")
            page.click("#outline")
            expect(page.locator("#outline")).to_have_attribute("title", "Outline colours: dark (O)")
            page.locator("#canvas").focus()
            page.keyboard.press("o")
            expect(page.locator("#outline")).to_have_attribute("title", "Outline colours: signal (O)")
            page.keyboard.press("h")
            expect(page.locator("#solo")).to_have_attribute("aria-pressed", "true")
            page.click("#solo")
            expect(page.locator("#solo")).to_have_attribute("aria-pressed", "false")
            assert not errors
        finally:
            browser.close()
