"""Concurrent annotators on SQLite and PostgreSQL: every item ends with exactly K votes, none lost."""

from __future__ import annotations

import json
import shutil
import threading

import pytest
from sqlalchemy import text

from cocotasks.annotate.accounts import add_annotators, authenticate
from cocotasks.annotate.audit import audit_campaign
from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.queue import Item
from cocotasks.annotate.request import CAMPAIGN_KEY
from cocotasks.annotate.submissions import my_submissions, submit
from cocotasks.annotate.views import job_json
from tests.annotate.conftest import PASSWORD, Browser, import_world, lease, selectable


def _race(store: Campaign, annotators: int) -> list[tuple]:
    """``annotators`` threads loop next job → submit (each submit sent twice) until nothing is left."""
    users = add_annotators(store.engine, annotators, prefix="t")
    names = {u.id: u.name for u in users}
    sent: dict[int, list] = {u.id: [] for u in users}
    errors: list[BaseException] = []

    def work(user_id: int) -> None:
        try:
            while (item := lease(store, user_id)) is not None:
                chosen = selectable(store, item)[: 1 + user_id % 3]
                key = (item.task, item.image_id)
                first = submit(store, user_id, *key, chosen, False)
                assert submit(store, user_id, *key, chosen, False) == first
                sent[user_id].append((*key, chosen))
        except BaseException as exc:  # surfaced in the main thread
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(u.id,)) for u in users]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert not errors, errors
    return sorted((names[u], t, i, chosen) for u, rows in sent.items() for t, i, chosen in rows)


def _check(store: Campaign, sent: list[tuple]) -> None:
    audit = audit_campaign(store.engine)
    assert audit.leases == 0 and audit.open_items == (0, 0)
    assert len(audit.votes_per_item) == 12 and all(done == n == 5 for done, n in audit.votes_per_item)
    assert audit.choices == sent


def test_concurrent_annotators_on_sqlite(store):
    _check(store, _race(store, 8))


@pytest.mark.postgres
def test_concurrent_annotators_on_postgres(pg_url, world):
    store = Campaign.create(pg_url)
    try:
        import_world(store, world)
        _check(store, _race(store, 8))
    finally:
        store.close()


@pytest.mark.postgres
def test_web_app_on_postgres(pg_app):
    alice = Browser(pg_app.test_client())
    assert alice.login("alice").status_code == 302
    job = alice.next_job()
    ids = [o["id"] for o in job["objects"] if not o["crowd"]]
    payload = {"task": job["task"]["number"], "image_id": job["image"]["id"], "selected": ids[:2], "none": False}
    assert alice.post_json("/api/submit", payload).status_code == 200
    assert alice.post_json("/api/submit", {**payload, "selected": [1]}).status_code == 400
    engine = pg_app.extensions[CAMPAIGN_KEY].engine
    assert my_submissions(engine, authenticate(engine, "alice", PASSWORD).id)[0]["selected"] == sorted(ids[:2])


@pytest.mark.postgres
def test_coco_annotation_ids_beyond_32_bits_on_postgres(pg_url, world, tmp_path):
    copy = tmp_path / "world"
    shutil.copytree(world, copy)
    data = json.loads((copy / "instances.json").read_text())
    big = data["annotations"][0]
    big["id"] = 900100000000  # COCO numbers its crowd regions so
    (copy / "instances.json").write_text(json.dumps(data))
    store = Campaign.create(pg_url)
    try:
        import_world(store, copy)
        with store.engine.connect() as conn:
            item_id, task = conn.execute(
                text("SELECT id, task FROM items WHERE image_id = :i ORDER BY id LIMIT 1"), {"i": big["image_id"]}
            ).one()
        item = Item(item_id, task, big["image_id"])
        assert big["id"] in selectable(store, item)
        user = add_annotators(store.engine, 1)[0]
        assert job_json(store, user.id, item)["objects"][-1]["id"] == big["id"]
    finally:
        store.close()
