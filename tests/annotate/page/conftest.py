"""Fixtures of the annotation page's browser tests: Chromium at two window sizes, served campaigns
(the generated world and COCO128's kite field)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cocotasks.annotate.accounts import add_user
from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.importer import import_campaign
from tests.annotate.conftest import CHROMIUM, CHROMIUM_ARGS, PASSWORD

VIEWPORTS = {"1280x720": {"width": 1280, "height": 720}, "400x800": {"width": 400, "height": 800}}
KITE_IMAGE = 149  # COCO128's kite field: 12 people, 6 kites and 4 cars, most of them a few pixels tall
SECOND_IMAGE = 257  # a street scene, the second job of the kite campaign



@pytest.fixture(scope="module")
def chromium():
    """One headless Debian Chromium per test module (closed before other modules start their own)."""
    if not CHROMIUM.exists():
        pytest.skip("Debian's chromium is not installed (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield browser
        browser.close()


@pytest.fixture(params=list(VIEWPORTS))
def viewport(request) -> dict:
    """Each page test runs at 1280×720 and at 400×800 (a phone); ``name`` labels the screenshots."""
    return {"name": request.param, **VIEWPORTS[request.param]}


@pytest.fixture
def page(chromium, viewport):
    """A fresh browser context (no cookies, no storage) and page at the test's window size."""
    context = chromium.new_context(viewport={"width": viewport["width"], "height": viewport["height"]})
    tab = context.new_page()
    yield tab
    context.close()


@pytest.fixture(scope="session")
def kite_template(shared_data, tmp_path_factory) -> Path:
    """A campaign of task 1 on COCO128's kite field, then a street scene; annotator ``alice``, admin ``root``.

    A test module uses it in place of the generated world by overriding ``campaign_template`` with it.
    """
    root = shared_data / "coco128"
    lists = tmp_path_factory.mktemp("kite_lists")
    (lists / "imgIds_task_1_train.txt").write_text(f"{KITE_IMAGE}\n{SECOND_IMAGE}\n")
    db = tmp_path_factory.mktemp("kite_db") / "campaign.db"
    store = Campaign.create(str(db))
    import_campaign(store.engine,
        [root / "annotations" / "instances_train2017.json"], lists, root / "images" / "train2017", progress=False
    )
    add_user(store.engine, "alice", "annotator", PASSWORD)
    add_user(store.engine, "root", "admin", PASSWORD)
    store.close()
    return db


@pytest.fixture(scope="session")
def kite_objects(shared_data) -> list[dict]:
    """The kite field's COCO annotations, in id order (the page's list order)."""
    data = json.loads((shared_data / "coco128" / "annotations" / "instances_train2017.json").read_text())
    return sorted((a for a in data["annotations"] if a["image_id"] == KITE_IMAGE), key=lambda a: a["id"])
