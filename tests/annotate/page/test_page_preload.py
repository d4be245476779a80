"""The next job's picture is fetched while the current one is worked on, so a submit shows it from the cache."""

from __future__ import annotations

import pytest
from playwright.sync_api import expect

from tests.annotate.page.actions import leased, open_job, shot

pytestmark = [pytest.mark.browser, pytest.mark.slow]

IMAGE_REQUESTS = """() => performance.getEntriesByType('resource')
  .filter((r) => new URL(r.name).pathname.startsWith('/image/'))
  .map((r) => ({path: new URL(r.name).pathname, start: r.startTime, bytes: r.transferSize}))"""


def test_after_a_submit_the_next_picture_comes_from_the_cache(live_server, store, page, viewport, artefacts):
    open_job(page, live_server, "alice")
    _, first = leased(store)
    page.wait_for_function(f"() => ({IMAGE_REQUESTS})().length >= 2")  # the current picture, then the foreseen one
    submitted_at = page.evaluate("() => performance.now()")
    page.locator("#object-list li").first.click()
    page.keyboard.press("Enter")
    expect(page.locator("#progress-text")).to_contain_text("1 done")
    _, second = leased(store)
    assert second != first  # the world's second job shows another picture
    expect(page.locator("#canvas image")).to_have_attribute("href", f"/image/{second}")
    page.wait_for_function("() => performance.getEntriesByName('cocotasks:image').length >= 2")
    shot(page, artefacts, viewport, "preloaded_next")
    requests = [r for r in page.evaluate(IMAGE_REQUESTS) if r["path"] == f"/image/{second}"]
    assert any(r["start"] < submitted_at and r["bytes"] > 0 for r in requests), requests  # fetched before the submit
    assert all(r["bytes"] == 0 for r in requests if r["start"] > submitted_at), requests  # not over the network again
