"""Fixtures of the annotation tests: a generated world, an imported SQLite campaign, the app and clients."""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from werkzeug.serving import make_server

from cocotasks.annotate.accounts import add_user
from cocotasks.annotate.app import create_app
from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.db import read_tx, rows, write_tx
from cocotasks.annotate.importer import import_campaign
from cocotasks.annotate.queue import Item, lease_next
from cocotasks.annotate.request import CAMPAIGN_KEY
from tests.annotate.pg import fresh_database, postgres_available, postgres_server
from tests.annotate.world import make_world

PASSWORD = "correct horse battery"


@pytest.fixture(scope="session")
def world(tmp_path_factory) -> Path:
    """A generated world of 6 images with polygon, RLE and crowd masks, tasks 1 and 10."""
    root = tmp_path_factory.mktemp("world")
    make_world(root)
    return root


def import_world(store: Campaign, world: Path) -> None:
    """Import the generated world into ``store``."""
    import_campaign(store.engine, [world / "instances.json"], world / "lists", world / "images", progress=False)


def selectable(store: Campaign, item: Item) -> list[int]:
    """The ids of the objects an annotator may choose on ``item``'s image."""
    with read_tx(store.engine) as conn:
        query = "SELECT id FROM objects WHERE image_id = :i AND iscrowd = 0 ORDER BY id"
        found = rows(conn, query, {"i": item.image_id})
    return [ann_id for (ann_id,) in found]


def lease(store: Campaign, user_id: int, now: float | None = None) -> Item | None:
    """Lease the next job of an annotator in a transaction of its own, as ``/api/next`` does (None: nothing left)."""
    with write_tx(store.engine) as conn:
        now = time.time() if now is None else now
        return lease_next(conn, user_id, now, store.annotators_per_item, store.lease_seconds).item


@pytest.fixture(scope="session")
def campaign_template(tmp_path_factory, world) -> Path:
    """The imported fixture campaign on SQLite, built once and copied by :func:`store`."""
    path = tmp_path_factory.mktemp("template") / "campaign.db"
    campaign = Campaign.create(str(path))
    import_world(campaign, world)
    add_user(campaign.engine, "alice", "annotator", PASSWORD)
    add_user(campaign.engine, "bob", "annotator", PASSWORD)
    add_user(campaign.engine, "root", "admin", PASSWORD)
    campaign.close()
    return path


@pytest.fixture
def store(tmp_path, campaign_template) -> Campaign:
    """A campaign on a fresh SQLite file with the world imported and users alice, bob (annotators), root (admin)."""
    shutil.copy(campaign_template, tmp_path / "campaign.db")
    campaign = Campaign.open(str(tmp_path / "campaign.db"))
    yield campaign
    campaign.close()


@pytest.fixture
def app(store, tmp_path):
    """The app on the fixture campaign (CSRF checks on, as in production)."""
    return create_app(
        {
            "DATABASE_URL": str(tmp_path / "campaign.db"),
            "SECRET_KEY": "test-secret",
            "INSTANCE_PATH": str(tmp_path / "instance"),
        }
    )


class Browser:
    """A test client that logs in and sends the CSRF token the way the page's script does."""

    def __init__(self, client) -> None:
        self.client = client
        self.token: str | None = None

    def page_token(self, path: str = "/login") -> str:
        html = self.client.get(path).get_data(as_text=True)
        return re.search(r'name="csrf-token" content="([^"]+)"', html).group(1)

    def login(self, name: str, password: str = PASSWORD):
        token = self.page_token("/login")
        response = self.client.post("/login", data={"name": name, "password": password, "csrf_token": token})
        if response.status_code == 302:
            self.token = self.page_token("/")
        return response

    def post_json(self, path: str, payload: dict | None = None, token: bool = True):
        headers = {"X-CSRFToken": self.token} if token and self.token else {}
        return self.client.post(path, json=payload or {}, headers=headers)

    def next_job(self) -> dict | None:
        response = self.post_json("/api/next")
        assert response.status_code == 200, response.get_data(as_text=True)
        return response.get_json()["job"]


@pytest.fixture
def browser(app):
    """A function making logged-in :class:`Browser` clients: ``browser("alice")``."""

    def make(name: str | None = None) -> Browser:
        b = Browser(app.test_client())
        if name is not None:
            assert b.login(name).status_code == 302
        return b

    return make


CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking"]


@contextlib.contextmanager
def serve_in_thread(app) -> Iterator[str]:
    """Serve ``app`` on a free loopback port in a background thread; yields its base URL."""
    server = make_server("127.0.0.1", 0, app, threaded=True)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_port}"
    finally:
        server.shutdown()
        thread.join(timeout=10)


@pytest.fixture
def live_server(app) -> Iterator[str]:
    """The fixture campaign's app served on a free loopback port (see :func:`serve_in_thread`); its base URL."""
    with serve_in_thread(app) as url:
        yield url


@pytest.fixture
def artefacts(tmp_path) -> Path:
    """Where screenshots go: ``$COCOTASKS_ARTIFACTS`` or the test's temporary folder."""
    folder = Path(os.environ.get("COCOTASKS_ARTIFACTS") or tmp_path / "artifacts")
    folder.mkdir(parents=True, exist_ok=True)
    return folder


@pytest.fixture(scope="session")
def pg_server():
    """URL of a PostgreSQL server for the session (skipped when none can be had)."""
    if not postgres_available():
        pytest.skip("no PostgreSQL: set COCOTASKS_TEST_PG_URL or apt-get install postgresql")
    with postgres_server() as url:
        yield url


@pytest.fixture
def pg_url(pg_server) -> str:
    """A fresh, empty PostgreSQL database."""
    return fresh_database(pg_server)


@pytest.fixture
def pg_app(pg_url, world, tmp_path):
    """The app on a fresh PostgreSQL campaign with the world imported and annotators alice and bob."""
    campaign = Campaign.create(pg_url)
    import_world(campaign, world)
    add_user(campaign.engine, "alice", "annotator", PASSWORD)
    add_user(campaign.engine, "bob", "annotator", PASSWORD)
    campaign.close()
    app = create_app({"DATABASE_URL": pg_url, "SECRET_KEY": "k", "INSTANCE_PATH": str(tmp_path / "instance")})
    yield app
    app.extensions[CAMPAIGN_KEY].close()
