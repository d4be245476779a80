"""``annotate init`` upgrades a campaign made by the last release before Alembic in place, every row kept.

The fixtures (``fixtures/release_campaign.db`` and its PostgreSQL dump) were built by that release
(commit 62e0b3a) with ``fixtures/make_release_campaign.py``.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from click.testing import CliRunner

from cocotasks.annotate.accounts import add_user, authenticate
from cocotasks.annotate.annotate_cli import annotate
from cocotasks.annotate.audit import audit_campaign
from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.db import make_engine, read_tx, rows
from cocotasks.annotate.schema import head_revision, metadata, revision
from cocotasks.io.errors import CocoTasksError

FIXTURES = Path(__file__).with_name("fixtures")
KEPT = {  # what the release's campaign holds, table by table, in a stable order
    "users": "SELECT id, name, role, password_hash, suspended FROM users ORDER BY id",
    "items": "SELECT id, task, image_id, split, position, done_count, extra FROM items ORDER BY id",
    "submissions": "SELECT item_id, user_id, selected, none_suitable, created_at FROM submissions ORDER BY id",
    "objects": "SELECT id, image_id, category_id, iscrowd, polygons FROM objects ORDER BY id",
    "leases": "SELECT item_id, user_id, expires_at FROM leases ORDER BY id",
    "sessions": "SELECT id, user_id FROM sessions",
    "login_failures": "SELECT name, address FROM login_failures",
    "settings": 'SELECT "key", value FROM settings WHERE "key" <> \'schema_version\' ORDER BY "key"',
}


def _contents(url: str) -> dict[str, list[tuple]]:
    engine = make_engine(url)
    try:
        with read_tx(engine) as conn:
            return {table: [tuple(row) for row in rows(conn, query)] for table, query in KEPT.items()}
    finally:
        engine.dispose()


def _differences(conn) -> list:
    """What Alembic finds different between the database and the MetaData. SQLite's reflection misses the
    release's unnamed inline ``UNIQUE`` of ``users.name`` (it is there: :func:`_upgrade_and_check` tries it);
    Alembic does not compare expression indexes (``ix_items_started``: checked by name here)."""
    catalogue = ("SELECT name FROM sqlite_master WHERE type = 'index'" if conn.dialect.name == "sqlite"
                 else "SELECT indexname FROM pg_indexes")
    assert "ix_items_started" in {name for (name,) in rows(conn, catalogue)}
    found = [d for d in compare_metadata(MigrationContext.configure(conn), metadata)
             if not (d[0] == "remove_index" and d[1].name == "ix_items_started")]
    if conn.dialect.name == "sqlite":
        found = [d for d in found if not (d[0] == "add_constraint" and d[1].name is None
                                           and [c.name for c in d[1].columns] == ["name"])]
    return found


def _upgrade_and_check(url: str) -> None:
    before = _contents(url)
    # what the release made: 5 users (annotator4 suspended), 12 items, 36 votes, a lease, a session, a failure
    assert [(name, suspended) for _, name, _, _, suspended in before["users"]] == [
        ("root", 0), ("annotator1", 0), ("annotator2", 0), ("annotator3", 0), ("annotator4", 1)]
    assert (len(before["items"]), len(before["submissions"]), len(before["leases"])) == (12, 36, 1)
    with pytest.raises(CocoTasksError, match="from before Alembic, this cocotasks needs 0004"):
        Campaign.open(url)
    result = CliRunner().invoke(annotate, ["init", "--db", url])
    assert result.exit_code == 0, result.output
    assert "3 annotators per item; adaptive redundancy up to 4 below agreement 0.65" in result.output
    assert _contents(url) == before  # every user, item, vote, lease and session kept
    engine = make_engine(url)
    try:
        assert revision(engine) == head_revision() == "0004"
        with engine.connect() as conn:  # the upgraded schema is the one the MetaData declares
            assert _differences(conn) == []
    finally:
        engine.dispose()
    store = Campaign.open(url)
    try:
        assert authenticate(store.engine, "annotator1", "password 1").name == "annotator1"
        assert authenticate(store.engine, "annotator4", "password 4") is None  # still suspended
        assert audit_campaign(store.engine).open_items == (9, 9)  # the stored count agrees with a recount
        with pytest.raises(CocoTasksError, match="already exists"):
            add_user(store.engine, "annotator1", "annotator", "another password")
    finally:
        store.close()
    again = CliRunner().invoke(annotate, ["init", "--db", url])
    assert again.exit_code == 0 and _contents(url) == before


def test_a_release_campaign_on_sqlite_is_upgraded_in_place(tmp_path):
    path = tmp_path / "campaign.db"
    shutil.copy(FIXTURES / "release_campaign.db", path)
    _upgrade_and_check(str(path))


@pytest.mark.postgres
def test_a_release_campaign_on_postgres_is_upgraded_in_place(pg_url):
    import psycopg

    with psycopg.connect(pg_url.replace("postgresql+psycopg://", "postgresql://"), autocommit=True) as conn:
        conn.execute((FIXTURES / "release_campaign_pg.sql").read_text())  # the release's pg_dump
    _upgrade_and_check(pg_url)


def test_a_fresh_campaign_has_the_declared_schema(tmp_path):
    store = Campaign.create(str(tmp_path / "campaign.db"))
    try:
        with store.engine.connect() as conn:
            assert _differences(conn) == []
    finally:
        store.close()


def test_a_database_of_an_older_schema_version_is_refused_with_what_to_do(tmp_path):
    import sqlite3

    path = tmp_path / "campaign.db"
    shutil.copy(FIXTURES / "release_campaign.db", path)
    with sqlite3.connect(path) as conn:
        conn.execute("UPDATE settings SET value = '3' WHERE key = 'schema_version'")
    result = CliRunner().invoke(annotate, ["init", "--db", str(path)])
    assert result.exit_code != 0 and "schema version 3: upgrade it with the release of schema version 4" in (
        result.output + str(result.exception))
