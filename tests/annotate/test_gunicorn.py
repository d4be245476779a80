"""Through a real gunicorn with 2 worker processes: the login throttle and the 503 of a read-only database hold."""

from __future__ import annotations

import psycopg
import pytest

from cocotasks.annotate.accounts import add_user
from cocotasks.annotate.audit import audit_campaign
from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.throttle import MAX_FAILURES
from tests.annotate.conftest import PASSWORD, import_world
from tests.annotate.live import Client, gunicorn

pytestmark = pytest.mark.slow


def test_the_login_throttle_holds_across_workers(tmp_path, store):
    db, pid_first = str(tmp_path / "campaign.db"), "%(p)s %(m)s %(U)s %(s)s"
    with gunicorn(db, tmp_path, workers=2, threads=2, access_format=pid_first) as (port, _):
        for _ in range(MAX_FAILURES):
            status, _ = Client(port).try_login("alice", "wrong password")  # a new connection each time
            assert status == 401
        status, headers = Client(port).try_login("alice", PASSWORD)
        assert status == 429 and 0 < int(headers["Retry-After"]) <= 900
        assert Client(port).try_login("bob", PASSWORD)[0] == 302  # the same address, another account: not locked
    posts = [line.split() for line in (tmp_path / "access.log").read_text().splitlines() if " POST /login " in line]
    assert len(posts) == MAX_FAILURES + 2 and len({pid for pid, *_ in posts}) == 2  # both workers answered


@pytest.mark.postgres
def test_a_database_turned_read_only_answers_503_in_every_worker(pg_url, world, tmp_path):
    store = Campaign.create(pg_url)
    import_world(store, world)
    add_user(store.engine, "alice", "annotator", PASSWORD)
    name = pg_url.rsplit("/", 1)[1]
    admin_url = pg_url.replace("postgresql+psycopg://", "postgresql://").rsplit("/", 1)[0] + "/postgres"
    try:
        with gunicorn(pg_url, tmp_path, workers=2, threads=2) as (port, _):
            alice = Client(port)
            alice.login("alice", PASSWORD)
            status, body, _ = alice.post_json("/api/next", {})
            assert status == 200
            job = body["job"]
            store.close()
            with psycopg.connect(admin_url, autocommit=True) as conn:
                conn.execute(f'ALTER DATABASE "{name}" SET default_transaction_read_only = on')
                conn.execute("SELECT pg_terminate_backend(pid) FROM pg_stat_activity WHERE datname = %s", (name,))
            payload = {"task": job["task"]["number"], "image_id": job["image"]["id"], "selected": [], "none": True}
            for _ in range(4):  # new connections each, so both workers' pools meet the read-only database
                client = Client(port)
                client.cookies, client.token = alice.cookies, alice.token
                status, body, _ = client.post_json("/api/submit", payload)
                assert (status, body) == (503, {"error": "database unavailable"})
    finally:
        with psycopg.connect(admin_url, autocommit=True) as conn:
            conn.execute(f'ALTER DATABASE "{name}" SET default_transaction_read_only = off')
        store.close()
    assert audit_campaign(Campaign.open(pg_url).engine).choices == []
