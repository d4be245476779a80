"""Two gunicorn instances against one PostgreSQL: annotators on either fill every item to exactly K, nothing lost."""

from __future__ import annotations

import contextlib
import threading

import pytest

from cocotasks.annotate.accounts import add_user
from cocotasks.annotate.audit import audit_campaign
from cocotasks.annotate.campaign import Campaign
from tests.annotate.conftest import PASSWORD, import_world
from tests.annotate.live import Client, gunicorn

pytestmark = [pytest.mark.slow, pytest.mark.postgres]


def finish(port: int, name: str, sent: list) -> None:
    """Log in on the server at ``port`` and do jobs until none is left, recording each submitted item."""
    client = Client(port)
    client.login(name, PASSWORD)
    while (job := client.post_json("/api/next", {})[1]["job"]) is not None:
        payload = {"task": job["task"]["number"], "image_id": job["image"]["id"], "selected": [], "none": True}
        status, _, _ = client.post_json("/api/submit", payload)
        assert status == 200
        sent.append((name, payload["task"], payload["image_id"]))


def test_two_servers_share_one_queue(pg_url, world, tmp_path):
    store = Campaign.create(pg_url, annotators_per_item=2)
    import_world(store, world)
    names = ["ann1", "ann2", "ann3", "ann4"]
    for name in names:
        add_user(store.engine, name, "annotator", PASSWORD)
    sent: list = []
    with contextlib.ExitStack() as stack:
        ports = []
        for n in (1, 2):
            (tmp_path / f"s{n}").mkdir()
            ports.append(stack.enter_context(gunicorn(pg_url, tmp_path / f"s{n}", workers=1, threads=2)).port)
        threads = [threading.Thread(target=finish, args=(ports[i % 2], name, sent)) for i, name in enumerate(names)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    audit = audit_campaign(store.engine)
    assert audit.votes_per_item and all(pair == (2, 2) for pair in audit.votes_per_item)
    assert len(sent) == 2 * len(audit.votes_per_item) == len(set(sent))
    assert audit.leases == 0 and audit.open_items == (0, 0)
    assert audit.choices == sorted((name, task, image, []) for name, task, image in sent)  # stored == sent
    served = {name for name, _, _ in sent}
    assert served & {"ann1", "ann3"} and served & {"ann2", "ann4"}  # the annotators of both servers worked
    store.close()
