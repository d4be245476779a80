"""The picture in Chromium at 1280×720 and 400×800: zoom and pan, number badges, outline and selection styles.

The generated world's first job has, in list order: a 30×30 square at (10, 10), a split object (two
20×20 squares at x = 60), a 40×30 box at (100, 10) and a disc from RLE; its crowd region is not numbered.
"""

from __future__ import annotations

import math
import re

import pytest
from playwright.sync_api import expect

from tests.annotate.page.actions import geometry, open_job, shot

pytestmark = [pytest.mark.browser, pytest.mark.slow]
WIDTH = 160  # the world's image size in pixels


def _ids(page) -> list[int]:
    return [int(v) for v in page.locator("#object-list li").evaluate_all("rows => rows.map(r => r.dataset.ann)")]


def _image_x(view: dict, client_x: float) -> float:
    """The image pixel column under a screen column."""
    return (client_x - view["image"]["x"]) * WIDTH / view["image"]["w"]


def _hover_classes(page, ann: int) -> list[bool]:
    return page.evaluate(
        """id => [`.shapes g[data-ann="${id}"]`, `.badges g[data-ann="${id}"]`, `#object-list li[data-ann="${id}"]`]
             .map(s => document.querySelector(s).classList.contains("hover"))""",
        ann,
    )


def test_zoom_and_pan_keep_the_outlines_on_the_picture(live_server, page, viewport, artefacts):
    open_job(page, live_server, "alice")
    square = _ids(page)[0]
    view = geometry(page, square)
    scale = view["image"]["w"] / WIDTH  # screen pixels per image pixel at 100 %
    assert view["shape"]["x"] == pytest.approx(view["image"]["x"] + 10 * scale, abs=0.6)
    assert view["shape"]["w"] == pytest.approx(30 * scale, abs=0.6)

    # the wheel zooms around the pointer: the image pixel under it stays under it
    px = view["shape"]["x"] + view["shape"]["w"] / 2
    py = view["shape"]["y"] + view["shape"]["h"] / 2
    page.mouse.move(px, py)
    under = _image_x(view, px)
    page.mouse.wheel(0, -300)
    expect(page.locator("#zoom-level")).to_have_text(f"{round(100 * math.exp(300 * 0.0015))} %")  # 157 %
    zoomed = geometry(page, square)
    assert zoomed["image"]["w"] == pytest.approx(view["image"]["w"] * math.exp(0.45), rel=1e-3)
    assert _image_x(zoomed, px) == pytest.approx(under, abs=0.3)
    k = zoomed["image"]["w"] / WIDTH
    assert zoomed["shape"]["x"] == pytest.approx(zoomed["image"]["x"] + 10 * k, abs=0.6)  # still aligned
    assert zoomed["shape"]["w"] == pytest.approx(30 * k, abs=0.6)
    shot(page, artefacts, viewport, "zoom_wheel")

    # +, - and 0; Shift+arrows pan by 60 screen pixels
    page.keyboard.press("0")
    expect(page.locator("#zoom-level")).to_have_text("100 %")
    for _ in range(6):
        page.keyboard.press("+")
    expect(page.locator("#zoom-level")).to_have_text(f"{round(100 * 1.25**6)} %")  # 381 %
    page.keyboard.press("-")
    expect(page.locator("#zoom-level")).to_have_text(f"{round(100 * 1.25**5)} %")  # 305 %
    before = geometry(page, square)
    page.keyboard.press("Shift+ArrowRight")
    page.keyboard.press("Shift+ArrowDown")
    after = geometry(page, square)
    assert after["image"]["x"] == pytest.approx(before["image"]["x"] - 60, abs=0.5)
    assert after["image"]["y"] == pytest.approx(before["image"]["y"] - 60, abs=0.5)
    assert after["shape"]["x"] - after["image"]["x"] == pytest.approx(
        before["shape"]["x"] - before["image"]["x"], abs=0.5
    )

    # a drag pans and is no click: nothing gets chosen
    start = geometry(page, square)
    page.mouse.move(start["svg"]["x"] + 150, start["svg"]["y"] + 120)
    page.mouse.down()
    page.mouse.move(start["svg"]["x"] + 110, start["svg"]["y"] + 100, steps=8)
    page.mouse.up()
    dragged = geometry(page, square)
    assert dragged["image"]["x"] == pytest.approx(start["image"]["x"] - 40, abs=0.5)
    assert dragged["image"]["y"] == pytest.approx(start["image"]["y"] - 20, abs=0.5)
    expect(page.locator(".shapes g.selected")).to_have_count(0)
    shot(page, artefacts, viewport, "zoom_keys_pan")

    # the picture cannot be dragged off at 100 %
    page.keyboard.press("0")
    whole = geometry(page, square)
    page.mouse.move(whole["svg"]["x"] + 100, whole["svg"]["y"] + 60)
    page.mouse.down()
    page.mouse.move(whole["svg"]["x"] + 10, whole["svg"]["y"] + 10, steps=5)
    page.mouse.up()
    assert geometry(page, square)["image"] == whole["image"]


def test_touchpad_and_touch_pinch_zoom(live_server, chromium, viewport, artefacts):
    context = chromium.new_context(viewport={"width": viewport["width"], "height": viewport["height"]}, has_touch=True)
    try:
        page = context.new_page()
        open_job(page, live_server, "alice")
        square = _ids(page)[0]
        view = geometry(page, square)
        cx, cy = view["svg"]["x"] + view["svg"]["w"] / 2, view["svg"]["y"] + view["svg"]["h"] / 2
        page.mouse.move(cx, cy)
        page.keyboard.down("Control")  # a touchpad pinch arrives as a wheel with Ctrl
        page.mouse.wheel(0, -50)
        page.keyboard.up("Control")
        expect(page.locator("#zoom-level")).to_have_text(f"{round(100 * math.exp(0.5))} %")  # 165 %
        page.keyboard.press("0")

        # two fingers moving apart from 40 px to 120 px: the picture grows threefold
        cdp = context.new_cdp_session(page)

        def touch(kind: str, spread: float) -> None:
            points = [{"x": cx - spread / 2, "y": cy, "id": 0}, {"x": cx + spread / 2, "y": cy, "id": 1}]
            cdp.send("Input.dispatchTouchEvent", {"type": kind, "touchPoints": [] if kind == "touchEnd" else points})

        touch("touchStart", 40)
        for spread in range(50, 130, 10):
            touch("touchMove", spread)
        touch("touchEnd", 120)
        expect(page.locator("#zoom-level")).to_have_text("300 %")
        pinched = geometry(page, square)
        assert pinched["image"]["w"] == pytest.approx(3 * view["image"]["w"], rel=0.01)
        shot(page, artefacts, viewport, "pinch")
    finally:
        context.close()


def test_number_badges_match_the_list_and_hover_links_all_three(live_server, page, viewport, artefacts):
    open_job(page, live_server, "alice")
    ids = _ids(page)
    assert len(ids) == 4  # the crowd region has no number
    badges = page.locator(".badges g.badge")
    assert badges.evaluate_all("bs => bs.map(b => b.querySelector('text').textContent)") == ["1", "2", "3", "4"]
    assert [int(v) for v in badges.evaluate_all("bs => bs.map(b => b.dataset.ann)")] == ids
    assert page.locator("#object-list li .num").all_text_contents() == ["1", "2", "3", "4"]
    view = geometry(page, ids[0])
    k = view["image"]["w"] / WIDTH
    badge = view["badge"]
    assert badge["x"] + badge["w"] / 2 == pytest.approx(view["image"]["x"] + 10 * k, abs=1)  # at its top-left corner
    assert badge["y"] + badge["h"] / 2 == pytest.approx(view["image"]["y"] + 10 * k, abs=1)
    assert badge["h"] == pytest.approx(12 * 1.4, abs=0.5)  # 12 px text whatever the zoom

    page.hover(f'.badges g[data-ann="{ids[0]}"]')
    assert _hover_classes(page, ids[0]) == [True, True, True]
    shot(page, artefacts, viewport, "badge_hover")
    page.hover(f'#object-list li[data-ann="{ids[2]}"]')
    assert _hover_classes(page, ids[2]) == [True, True, True]
    assert _hover_classes(page, ids[0]) == [False, False, False]
    box = geometry(page, ids[2])["shape"]
    page.mouse.move(box["x"] + box["w"] / 2, box["y"] + box["h"] / 2)
    assert _hover_classes(page, ids[2]) == [True, True, True]
    page.click(f'.badges g[data-ann="{ids[1]}"]')  # a click on the number chooses the object
    expect(page.locator(f'#object-list li[data-ann="{ids[1]}"]')).to_have_class(re.compile(r"\bselected\b"))

    # the badge keeps its size when zoomed, and stays at the corner
    for _ in range(4):
        page.keyboard.press("+")
    zoomed = geometry(page, ids[0])
    k = zoomed["image"]["w"] / WIDTH
    assert zoomed["badge"]["h"] == pytest.approx(12 * 1.4, abs=0.5)
    assert zoomed["badge"]["x"] + zoomed["badge"]["w"] / 2 == pytest.approx(zoomed["image"]["x"] + 10 * k, abs=1)


def _style(page, selector: str, *props: str) -> list[str]:
    return page.evaluate(
        "([s, props]) => { const c = getComputedStyle(document.querySelector(s)); return props.map(p => c[p]); }",
        [selector, list(props)],
    )


def test_halo_outline_colours_selection_pattern_opacity_and_alone(live_server, page, viewport, artefacts):
    open_job(page, live_server, "alice")
    ids = _ids(page)
    shape = f'.shapes g[data-ann="{ids[0]}"] polygon'
    halo = f'.halos g[data-ann="{ids[0]}"] polygon'
    other = f'.shapes g[data-ann="{ids[2]}"] polygon'
    assert _style(page, shape, "stroke", "strokeWidth") == ["rgb(232, 251, 255)", "1.5px"]  # light line …
    assert _style(page, halo, "stroke", "strokeWidth") == ["rgb(8, 19, 28)", "4px"]  # … on a dark halo
    page.keyboard.press("o")
    assert _style(page, shape, "stroke")[0] == "rgb(11, 11, 11)"
    assert _style(page, halo, "stroke")[0] == "rgb(255, 255, 255)"
    shot(page, artefacts, viewport, "outline_dark")
    page.keyboard.press("o")
    assert _style(page, shape, "stroke")[0] == "rgb(255, 43, 214)"
    page.keyboard.press("o")
    assert _style(page, shape, "stroke")[0] == "rgb(232, 251, 255)"

    # selection: a striped pattern and a thicker outline of the same colour, not a colour change alone
    page.click(f'#object-list li[data-ann="{ids[0]}"]')
    page.mouse.move(0, 0)
    fill, width, stroke = _style(page, shape, "fill", "strokeWidth", "stroke")
    assert fill.startswith('url("#overlay-hatch-') and width == "3.5px"
    assert stroke == _style(page, other, "stroke")[0]
    assert _style(page, other, "fill", "strokeWidth") == ["rgb(69, 123, 157)", "1.5px"]
    assert page.locator(".badges g.selected").count() == 1
    shot(page, artefacts, viewport, "selected")

    # the mask opacity control
    assert _style(page, other, "fillOpacity") == ["0.35"]
    page.locator("#opacity").fill("80")
    assert _style(page, other, "fillOpacity") == ["0.8"]
    page.locator("#opacity").fill("0")
    assert _style(page, other, "fillOpacity") == ["0"]
    page.locator("#opacity").fill("35")

    # H: the highlighted object alone (J moves the highlight along the list)
    page.locator("#canvas").focus()
    page.keyboard.press("j")
    page.keyboard.press("j")
    page.keyboard.press("h")
    expect(page.locator("#solo")).to_have_attribute("aria-pressed", "true")
    expect(page.locator(".shapes g.object:visible")).to_have_count(1)
    expect(page.locator(f'.shapes g[data-ann="{ids[1]}"]')).to_be_visible()
    expect(page.locator(".badges g.badge:visible")).to_have_count(1)
    expect(page.locator(".crowds g.crowd:visible")).to_have_count(0)
    shot(page, artefacts, viewport, "alone")
    page.keyboard.press("h")
    expect(page.locator(".shapes g.object:visible")).to_have_count(4)
    expect(page.locator(".crowds g.crowd:visible")).to_have_count(1)
