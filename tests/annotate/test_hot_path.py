"""What one job costs the database: statements and round trips of /api/next and /api/submit, on both backends.

Counts, not timings (benchmarks/bench_annotate.py times them): a statement that sneaks back into the hot
path (a settings read, a ping per request, a re-count, a second candidate query) fails these budgets.
"""

from __future__ import annotations

import collections

import pytest
from sqlalchemy import event, text

from cocotasks.annotate import db
from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.db import current_setting, read_tx, run, set_setting, write_tx
from cocotasks.annotate.request import CAMPAIGN_KEY
from tests.annotate.conftest import Browser, import_world

# per request: its statements, with BEGIN and COMMIT (PostgreSQL: every one a round trip, and pool_pre_ping's
# ping at the one checkout); a writing request is one write transaction, its session lookup included
SQLITE_BUDGET = {
    # BEGIN IMMEDIATE, session lookup, lease sweep, renewal, candidates (with the job's object count and progress),
    # new lease
    "next": ["BEGIN", "session", "DELETE", "UPDATE", "SELECT", "INSERT", "COMMIT"],
    # BEGIN IMMEDIATE, session lookup, the item's state, the vote, the lease released, the item's count
    "submit": ["BEGIN", "session", "SELECT", "INSERT", "DELETE", "UPDATE", "COMMIT"],
}
POSTGRES_BUDGET = {
    # session lookup; sweep + renewal, candidates, item lock, new lease
    "next": ["ping", "BEGIN", "session", "WITH", "SELECT", "SELECT", "INSERT", "COMMIT"],
    # session lookup; the item's state under its lock, vote + lease release + count
    "submit": ["ping", "BEGIN", "session", "SELECT", "WITH", "COMMIT"],
}


def with_one_request(budget: dict[str, list[str]]) -> dict[str, list[str]]:
    """The budgets and, as ``job``, a submit that asks for the next job (one request a job): the submit's statements,
    then, in a transaction of its own, the next's without its ping and session lookup."""
    lease = budget["next"][budget["next"].index("session") + 1:]
    return {**budget, "job": [*budget["submit"], "BEGIN", *lease]}


class RoundTrips:
    """Every statement the app sends (through SQLAlchemy, BEGIN and COMMIT, pings), as its first word."""

    def __init__(self, engine, monkeypatch) -> None:
        self.sent: list[str] = []
        ping = engine.dialect.do_ping
        monkeypatch.setattr(engine.dialect, "do_ping", lambda c: self.sent.append("ping") or ping(c))
        event.listen(engine, "before_cursor_execute", lambda *a: self.sent.append(self.word(a[2])))
        event.listen(engine, "commit", lambda _c: self.sent.append("COMMIT"))  # sqlite3 commits by a call
        if db.is_postgres(engine):  # psycopg sends BEGIN with a transaction's first statement
            event.listen(engine, "begin", lambda _c: self.sent.append("BEGIN"))
            event.listen(engine, "rollback", lambda _c: self.sent.append("ROLLBACK"))

    @staticmethod
    def word(statement: str) -> str:
        return "session" if "FROM sessions s" in statement else statement.split()[0]

    def take(self) -> list[str]:
        sent, self.sent = self.sent, []
        return sent


def _second_vote_on_an_item(app, monkeypatch) -> dict[str, list[str]]:
    """What bob's next and submit send, on the item alice voted on just before (so the process knows it); then what
    his submit sends when it asks for the job after it (``job``), on items alice voted on before too."""
    alice, bob = Browser(app.test_client()), Browser(app.test_client())
    assert alice.login("alice").status_code == 302 and bob.login("bob").status_code == 302
    job = alice.next_job()
    payload = {"task": job["task"]["number"], "image_id": job["image"]["id"], "selected": [], "none": True}
    assert alice.post_json("/api/submit", payload).status_code == 200
    trips = RoundTrips(app.extensions[CAMPAIGN_KEY].engine, monkeypatch)
    again = bob.next_job()  # the most loaded open item: the one alice started
    assert (again["task"]["number"], again["image"]["id"]) == (payload["task"], payload["image_id"])
    sent = {"next": trips.take()}
    assert bob.post_json("/api/submit", payload).status_code == 200
    sent["submit"] = trips.take()
    ahead = []  # alice votes on the next two items, so that bob's next two jobs are on items the process knows
    for _ in range(2):
        job = alice.next_job()
        ahead.append({"task": job["task"]["number"], "image_id": job["image"]["id"], "selected": [], "none": True})
        assert alice.post_json("/api/submit", ahead[-1]).status_code == 200
    again = bob.next_job()
    assert (again["task"]["number"], again["image"]["id"]) == (ahead[0]["task"], ahead[0]["image_id"])
    trips.take()
    following = bob.post_json("/api/submit", {**ahead[0], "next": True}).get_json()["job"]
    sent["job"] = trips.take()
    assert (following["task"]["number"], following["image"]["id"]) == (ahead[1]["task"], ahead[1]["image_id"])
    return sent


def test_a_job_on_sqlite_costs_seven_and_seven_statements_or_thirteen_in_one_request(app, store, monkeypatch):
    assert _second_vote_on_an_item(app, monkeypatch) == with_one_request(SQLITE_BUDGET)


@pytest.mark.postgres
def test_a_job_on_postgres_costs_eight_and_six_round_trips_or_twelve_in_one_request(pg_app, monkeypatch):
    assert _second_vote_on_an_item(pg_app, monkeypatch) == with_one_request(POSTGRES_BUDGET)


def test_settings_come_from_a_recent_copy_and_this_process_sees_its_own_changes_at_once(store, monkeypatch):
    with write_tx(store.engine) as conn:
        set_setting(conn, "gold_rate", "0.25")
    with read_tx(store.engine) as conn:
        assert current_setting(conn, "gold_rate", "0") == "0.25"
    with write_tx(store.engine) as conn:  # another process's change (not through this process's set_setting)
        run(conn, """UPDATE settings SET value = '0.5' WHERE "key" = 'gold_rate'""")
    with read_tx(store.engine) as conn:
        assert current_setting(conn, "gold_rate", "0") == "0.25"  # the copy, not a read per request
    monkeypatch.setattr("cocotasks.annotate.db.COPY_MAX_AGE_SECONDS", 0.0)
    with read_tx(store.engine) as conn:
        assert current_setting(conn, "gold_rate", "0") == "0.5"  # past its age: read again


def test_the_admin_page_reads_the_campaign_votes_once(browser):
    root = browser("root")
    engine = root.client.application.extensions[CAMPAIGN_KEY].engine
    statements = collections.Counter()
    event.listen(engine, "before_cursor_execute", lambda _c, _k, statement, *_: statements.update([statement]))
    assert root.client.get("/admin/").status_code == 200
    votes = [s for s in statements if "u.name, s.selected FROM submissions s" in s]
    assert len(votes) == 1 and statements[votes[0]] == 1


def test_an_import_leaves_postgres_counting_what_it_imported(pg_url, world):
    """The planner plans the queue with the tables' real counts (an import ends with ANALYZE), not those of the empty
    tables the schema made, with which it hash-joined every item on every lease."""
    campaign = Campaign.create(pg_url)
    import_world(campaign, world)
    with read_tx(campaign.engine) as conn:
        counts = "SELECT relname, reltuples FROM pg_class WHERE relname IN ('items', 'objects')"
        counted = dict(conn.execute(text(counts)).all())
        actual = {table: conn.execute(text(f"SELECT COUNT(*) FROM {table}")).scalar() for table in ("items", "objects")}
    campaign.close()
    assert min(actual.values()) > 0 and counted == actual
