"""COCO128's kite field (22 objects, most a few pixels tall) in Chromium at 1280×720 and 400×800: the layout,
the object list scrolling on its own, and the policy's rule said when a person is chosen."""

from __future__ import annotations

import re

import pytest
from playwright.sync_api import expect

from tests.annotate.page.actions import box, open_job, shot, submissions
from tests.annotate.page.conftest import KITE_IMAGE

pytestmark = [pytest.mark.browser, pytest.mark.slow]


@pytest.fixture(scope="session")
def campaign_template(kite_template):
    """This module's campaign: the kite field, then a street scene."""
    return kite_template


def test_layout_side_by_side_or_stacked_and_the_list_scrolls(live_server, page, viewport, artefacts):
    open_job(page, live_server, "alice")
    expect(page.locator("#object-list li")).to_have_count(22)
    svg, panel = box(page, "#canvas"), box(page, ".panel")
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
    last = box(page, "#object-list li:last-child")
    listed = box(page, "#object-list")
    assert listed["y"] <= last["y"] and last["y"] + last["height"] <= listed["y"] + listed["height"] + 1
    shot(page, artefacts, viewport, "kite_field")


def test_people_or_animals_chosen_get_a_soft_warning_and_are_recorded(
    live_server, store, kite_objects, page, viewport, artefacts
):
    open_job(page, live_server, "alice")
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
    assert submissions(store) == [(1, KITE_IMAGE, sorted([kite, person]), 0)]
    expect(warning).to_be_hidden()  # the next job starts clean
