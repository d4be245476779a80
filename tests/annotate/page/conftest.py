"""Fixtures of the annotation page's browser tests: Chromium at two window sizes, served campaigns
(the generated world and COCO128's kite field)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from cocotasks.annotate.app import create_app
from cocotasks.annotate.store import Store
from tests.annotate.conftest import CHROMIUM, CHROMIUM_ARGS, PASSWORD, serve_in_thread

VIEWPORTS = {"1280x720": {"width": 1280, "height": 720}, "400x800": {"width": 400, "height": 800}}
KITE_IMAGE = 149  # COCO128's kite field: 12 people, 6 kites and 4 cars, most of them a few pixels tall
SECOND_IMAGE = 257  # a street scene, the second job of the kite campaign

pytestmark = pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian's chromium is not installed")


@pytest.fixture(scope="session")
def chromium():
    """One headless Debian Chromium for the session."""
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


@pytest.fixture
def live_server(app):
    """The fixture campaign's app served on a free loopback port."""
    with serve_in_thread(app) as url:
        yield url


@pytest.fixture(scope="session")
def kite_template(shared_data, tmp_path_factory) -> Path:
    """A campaign of task 1 on COCO128's kite field, then a street scene; annotator ``ann``, admin ``root``."""
    root = shared_data / "coco128"
    lists = tmp_path_factory.mktemp("kite_lists")
    (lists / "imgIds_task_1_train.txt").write_text(f"{KITE_IMAGE}\n{SECOND_IMAGE}\n")
    db = tmp_path_factory.mktemp("kite_db") / "campaign.db"
    store = Store.create(str(db))
    store.import_campaign(
        [root / "annotations" / "instances_train2017.json"], lists, root / "images" / "train2017", progress=False
    )
    store.add_user("ann", "annotator", PASSWORD)
    store.add_user("root", "admin", PASSWORD)
    store.close()
    return db


@pytest.fixture
def kite_store(kite_template, tmp_path) -> Store:
    """A fresh copy of the kite campaign."""
    shutil.copy(kite_template, tmp_path / "kite.db")
    campaign = Store.open(str(tmp_path / "kite.db"))
    yield campaign
    campaign.close()


@pytest.fixture
def kite_server(kite_store, tmp_path):
    """The kite campaign's app served on a free loopback port."""
    app = create_app(
        {"DATABASE_URL": str(tmp_path / "kite.db"), "SECRET_KEY": "kite", "INSTANCE_PATH": str(tmp_path / "instance")}
    )
    with serve_in_thread(app) as url:
        yield url


@pytest.fixture(scope="session")
def kite_objects(shared_data) -> list[dict]:
    """The kite field's COCO annotations, in id order (the page's list order)."""
    data = json.loads((shared_data / "coco128" / "annotations" / "instances_train2017.json").read_text())
    return sorted((a for a in data["annotations"] if a["image_id"] == KITE_IMAGE), key=lambda a: a["id"])
