"""What the browser tests do and read: log in, open the first job, screenshots, geometry, the stored votes."""

from __future__ import annotations

from pathlib import Path

import orjson
from sqlalchemy import text

from tests.annotate.conftest import PASSWORD


def login(page, base: str, name: str, password: str = PASSWORD) -> None:
    """Log in through the form and wait for the page it leads to."""
    page.goto(base + "/login")
    page.fill("input[name=name]", name)
    page.fill("input[name=password]", password)
    page.click("button[type=submit]")
    page.wait_for_url(lambda url: "/login" not in url)


def open_job(page, base: str, name: str) -> None:
    """Log in, wait for the first job's outlines and close the policy shown on a session's first job."""
    login(page, base, name)
    page.wait_for_selector(".shapes g.object polygon")
    page.wait_for_selector("#policy[open]")
    page.keyboard.press("Escape")
    page.wait_for_selector("#policy:not([open])", state="attached")


def shot(page, artefacts: Path, viewport: dict, name: str) -> Path:
    """Save a screenshot ``page_<name>_<viewport>.png`` among the test artefacts."""
    path = artefacts / f"page_{name}_{viewport['name']}.png"
    page.screenshot(path=str(path))
    return path


GEOMETRY = """id => {
  const box = (e) => { const r = e.getBoundingClientRect(); return {x: r.x, y: r.y, w: r.width, h: r.height}; };
  const shape = document.querySelector(`.shapes g[data-ann="${id}"] polygon`);
  const badge = document.querySelector(`.badges g[data-ann="${id}"] rect`);
  return {image: box(document.querySelector("#canvas image")), shape: box(shape), badge: badge && box(badge),
          svg: box(document.getElementById("canvas")), zoom: document.getElementById("zoom-level").textContent};
}"""


def box(page, selector: str) -> dict:
    """The screen box of the first element matching ``selector``."""
    return page.locator(selector).bounding_box()


def geometry(page, ann_id: int) -> dict:
    """Screen boxes of the picture, the object's first outline and its badge, the svg, and the zoom text."""
    return page.evaluate(GEOMETRY, ann_id)


def submissions(store) -> list[tuple[int, int, list[int], int]]:
    """Every stored vote as (task, image id, chosen object ids, none suitable), oldest first."""
    with store.engine.connect() as conn:
        rows = conn.execute(
            text(
                "SELECT i.task, i.image_id, s.selected, s.none_suitable FROM submissions s "
                "JOIN items i ON i.id = s.item_id ORDER BY s.id"
            )
        ).all()
    return [(t, i, orjson.loads(sel), n) for t, i, sel, n in rows]


def leased(store) -> tuple[int, int]:
    """(task, image id) of the one open lease."""
    with store.engine.connect() as conn:
        return tuple(
            conn.execute(text("SELECT i.task, i.image_id FROM leases l JOIN items i ON i.id = l.item_id")).one()
        )
