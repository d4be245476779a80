"""Qualification before live work in the campaign server: gold first, held out below the pass score, let in."""

from __future__ import annotations

import io
import random
import zipfile

import orjson
import pytest
from click.testing import CliRunner

from cocotasks.annotate.accounts import add_user
from cocotasks.annotate.annotate_cli import annotate
from cocotasks.annotate.app import create_app
from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.campaign_quality import qualification_states
from cocotasks.annotate.db import read_tx, sql
from cocotasks.annotate.gold_import import import_gold
from cocotasks.annotate.qualification import set_qualification
from cocotasks.annotate.request import CAMPAIGN_KEY
from cocotasks.annotate.submissions import submit
from cocotasks.annotate.suspension import set_suspended
from tests.annotate.conftest import PASSWORD, import_world, lease, selectable
from tests.annotate.test_hot_path import POSTGRES_BUDGET, SQLITE_BUDGET, _second_vote_on_an_item, with_one_request
from tests.annotate.test_quality_control import _gold_files, _votes_per_item

# the gold items (_gold_files): task 5 on images 101 and 102, four selectable objects each, the first preferred
GOLD_IMAGES = {101: [1000, 1001, 1002, 1003], 102: [1005, 1006, 1007, 1008]}


def _init(db: str, *options: str) -> str:
    result = CliRunner().invoke(annotate, ["init", "--db", db, *options])
    assert result.exit_code == 0, result.output
    return result.output


def _import_gold(store, world, tmp_path) -> str:
    """Import the two gold items (rate 0.05: after qualification, gold is not due again soon); the database."""
    _gold_files(world, tmp_path / "gold")
    import_gold(store.engine, tmp_path / "gold", rate=0.05)
    return str(tmp_path / "campaign.db")


@pytest.fixture
def gold(store, world, tmp_path) -> str:
    """The fixture campaign with the two gold items; its database."""
    return _import_gold(store, world, tmp_path)


def _do(client, pick) -> dict | None:
    """One job over HTTP: ask for it, submit ``pick(selectable ids)``; the job (None: no job)."""
    job = client.next_job()
    if job is not None:
        chosen = pick([o["id"] for o in job["objects"] if not o["crowd"]])
        response = client.post_json("/api/submit", {"task": job["task"]["number"], "image_id": job["image"]["id"],
                                                    "selected": chosen, "none": not chosen})
        assert response.status_code == 200, response.get_data(as_text=True)
    return job


def _exported_voters(root) -> set[str]:
    """Who has votes in the admin page's export zip."""
    response = root.client.post("/admin/export", data={"csrf_token": root.token, "min_votes": "1"})
    assert response.status_code == 200
    with zipfile.ZipFile(io.BytesIO(response.data)) as archive:
        votes = [orjson.loads(archive.read(n)) for n in archive.namelist() if n.startswith("votes_")]
    return {a for split in votes for images in split.values() for ballots in images.values() for a in ballots}


def test_a_careful_annotator_passes_a_random_clicker_is_held_out_and_the_admin_lets_them_in(store, world, browser,
                                                                                            tmp_path):
    # the clicker did a live job before gold and qualification came: that vote counts until they fail
    clicker = browser("bob")
    assert _do(clicker, lambda ids: ids[:1])["task"]["number"] in (1, 10) and sum(_votes_per_item(store)) == 1
    gold = _import_gold(store, world, tmp_path)
    assert "qualification 2 gold jobs, pass 0.8" in _init(gold, "--qualification", "2", "--qualification-pass", "0.8")
    careful = browser("alice")
    assert [_do(careful, lambda ids: ids[:1])["task"]["number"] for _ in range(3)] == [5, 5, 1]  # gold first
    rng = random.Random(4)
    served = [_do(clicker, lambda ids: [a for a in ids if rng.random() < 0.5]) for _ in range(3)]
    assert [job["task"]["number"] for job in served[:2]] == [5, 5] and served[2] is None  # held out: no live job
    assert clicker.post_json("/api/next").get_json()["job"] is None  # and none later either
    root = browser("root")
    assert _exported_voters(root) == {"alice"}  # the clicker's early live vote left the export
    assert sum(_votes_per_item(store)) == 1  # and the K count: alice's
    quality = CliRunner().invoke(annotate, ["quality", "--db", gold]).output.splitlines()
    assert quality[0].endswith(",flagged,qualification,qualification_score")
    rows = {line.split(",")[0]: line.split(",")[-2:] for line in quality[1:]}
    assert rows["alice"] == ["qualified", "1.000"]
    state, score = rows["bob"]
    assert state == "not qualified" and float(score) < 0.8
    page = root.client.get("/admin/").get_data(as_text=True)
    assert "qualified (1.000)" in page and f"not qualified ({score})" in page and page.count(">Let in</button>") == 1
    assert root.client.post("/admin/admit", data={"name": "bob"}).status_code == 400  # no CSRF token
    assert root.client.post("/admin/admit", data={"name": "bob", "csrf_token": root.token}).status_code == 302
    assert _do(clicker, lambda ids: ids[:1])["task"]["number"] in (1, 10)  # let in: live work
    assert _exported_voters(root) == {"alice", "bob"}  # and the early vote counts again
    assert f"let in by admin ({score})" in root.client.get("/admin/").get_data(as_text=True)
    annotator = browser("alice")
    assert annotator.client.post("/admin/admit", data={"name": "bob", "csrf_token": annotator.token}).status_code == 403


def test_the_qualification_state_survives_a_restart(gold, store, tmp_path):
    set_qualification(store.engine, 2, 0.8)
    alice, bob = (add_user(store.engine, n, "annotator") for n in ("ann", "ben"))
    for user, pick in ((alice, lambda ids: ids[:1]), (bob, lambda ids: ids[1:])):
        for _ in range(2):
            item = lease(store, user.id)
            chosen = pick(selectable(store, item))
            submit(store, user.id, item.task, item.image_id, chosen, not chosen)
    store.close()
    app = create_app({"DATABASE_URL": gold, "SECRET_KEY": "k", "INSTANCE_PATH": str(tmp_path / "i")})
    again = app.extensions[CAMPAIGN_KEY]
    assert lease(again, alice.id).task in (1, 10) and lease(again, bob.id) is None
    with read_tx(again.engine) as conn:
        states = qualification_states(conn)
    assert states["ann"] == ("qualified", 1.0) and states["ben"] == ("not qualified", 0.0)  # ids[1:]: all wrong
    again.close()


def test_the_score_is_the_share_of_gold_objects_answered_right_over_the_first_n_gold_jobs(gold, store):
    set_qualification(store.engine, 2, 0.9)
    user = add_user(store.engine, "ann", "annotator")
    # ballots by gold image: on 101 the preferred 1000 and the wrong 1001 (3 of 4 objects right); on 102
    # nothing (3 of 4: all but the preferred 1005); 6 of 8 = 0.75 < 0.9
    ballots = {101: [1000, 1001], 102: []}
    for _ in range(2):
        item = lease(store, user.id)
        assert item.task == 5
        submit(store, user.id, item.task, item.image_id, ballots[item.image_id], not ballots[item.image_id])
    with read_tx(store.engine) as conn:
        assert qualification_states(conn)["ann"] == ("not qualified", 0.75)
    set_qualification(store.engine, 1, 0.7)  # N and P changed later: a stored state stays
    late = add_user(store.engine, "late", "annotator")
    first = lease(store, late.id)  # N = 1: only the first gold job counts
    submit(store, late.id, 5, first.image_id, [GOLD_IMAGES[first.image_id][0]], False)  # 4 of 4
    with read_tx(store.engine) as conn:
        states = qualification_states(conn)
    assert states["ann"] == ("not qualified", 0.75) and states["late"] == ("qualified", 1.0)
    assert lease(store, late.id).task in (1, 10)


def test_fewer_gold_items_than_n_qualify_on_all_of_them_and_none_gives_no_job(gold, store, tmp_path, world):
    said = _init(gold, "--qualification", "5")
    assert "qualification 5 gold jobs, pass 0.8" in said and "only 2 gold items: annotators qualify on all 2" in said
    user = add_user(store.engine, "ann", "annotator")
    item = lease(store, user.id)
    submit(store, user.id, 5, item.image_id, GOLD_IMAGES[item.image_id][:1], False)
    with read_tx(store.engine) as conn:
        assert qualification_states(conn)["ann"] == ("in progress 1/2", None)
    item = lease(store, user.id)
    submit(store, user.id, 5, item.image_id, GOLD_IMAGES[item.image_id][:1], False)
    assert lease(store, user.id).task in (1, 10)
    bare = tmp_path / "bare.db"
    assert "no gold items yet" in _init(str(bare), "--qualification", "3")
    campaign = Campaign.open(str(bare))
    import_world(campaign, world)
    waiting = add_user(campaign.engine, "ann", "annotator")
    assert lease(campaign, waiting.id) is None  # qualification cannot start without gold
    with read_tx(campaign.engine) as conn:
        assert qualification_states(conn)["ann"] == ("in progress 0/3", None)
    campaign.close()


def test_restoring_a_suspended_held_out_annotator_keeps_them_held_out(gold, store):
    set_qualification(store.engine, 2, 0.8)
    user = add_user(store.engine, "ben", "annotator")
    for _ in range(2):
        item = lease(store, user.id)
        submit(store, user.id, 5, item.image_id, GOLD_IMAGES[item.image_id][1:], False)
    set_suspended(store.engine, "ben", True)
    set_suspended(store.engine, "ben", False)
    with read_tx(store.engine) as conn:
        assert conn.execute(sql("SELECT suspended FROM users WHERE name = 'ben'")).scalar() == 2
    assert lease(store, user.id) is None
    result = CliRunner().invoke(annotate, ["admit", "--db", str(store.engine.url.database), "ben"])
    assert result.exit_code == 0 and "let ben in: 2 items recounted" in result.output
    assert lease(store, user.id).task in (1, 10)


def test_a_qualified_annotators_job_costs_one_statement_more(app, store, monkeypatch):
    set_qualification(store.engine, 1, 0.8)
    for name in ("alice", "bob"):
        CliRunner().invoke(annotate, ["admit", "--db", str(store.engine.url.database), name])
    sent = _second_vote_on_an_item(app, monkeypatch)
    # the user's qualification state, read before the candidates
    assert sent == with_one_request({"next": SQLITE_BUDGET["next"][:4] + ["SELECT"] + SQLITE_BUDGET["next"][4:],
                                     "submit": SQLITE_BUDGET["submit"]})


@pytest.mark.postgres
def test_qualification_on_postgres(pg_url, world, tmp_path):
    store = Campaign.create(pg_url)
    try:
        import_world(store, world)
        early = add_user(store.engine, "ben", "annotator")
        item = lease(store, early.id)  # a live vote before gold and qualification came
        submit(store, early.id, item.task, item.image_id, selectable(store, item)[:1], False)
        _gold_files(world, tmp_path / "gold")
        import_gold(store.engine, tmp_path / "gold", rate=0.05)
        set_qualification(store.engine, 2, 0.8)
        careful = add_user(store.engine, "ann", "annotator")
        for user, pick in ((careful, lambda ids: ids[:1]), (early, lambda ids: ids[1:])):
            for _ in range(2):
                gold_item = lease(store, user.id)
                assert gold_item.task == 5
                submit(store, user.id, 5, gold_item.image_id, pick(GOLD_IMAGES[gold_item.image_id]), False)
        assert lease(store, careful.id).task in (1, 10) and lease(store, early.id) is None
        assert sum(_votes_per_item(store)) == 0  # ben's live vote left the K count
        with read_tx(store.engine) as conn:
            assert qualification_states(conn) == {"ann": ("qualified", 1.0), "ben": ("not qualified", 0.0)}
        assert CliRunner().invoke(annotate, ["admit", "--db", pg_url, "ben"]).exit_code == 0
        assert sum(_votes_per_item(store)) == 1
    finally:
        store.close()


@pytest.mark.postgres
def test_a_qualified_annotators_job_costs_one_round_trip_more_on_postgres(pg_url, world, tmp_path, monkeypatch):
    store = Campaign.create(pg_url)
    try:
        import_world(store, world)
        set_qualification(store.engine, 1, 0.8)
        for name in ("alice", "bob"):
            add_user(store.engine, name, "annotator", PASSWORD)
            CliRunner().invoke(annotate, ["admit", "--db", pg_url, name])
        app = create_app({"DATABASE_URL": pg_url, "SECRET_KEY": "k", "INSTANCE_PATH": str(tmp_path)})
        try:
            sent = _second_vote_on_an_item(app, monkeypatch)
        finally:
            app.extensions[CAMPAIGN_KEY].close()
    finally:
        store.close()
    assert sent == with_one_request({"next": POSTGRES_BUDGET["next"][:4] + ["SELECT"] + POSTGRES_BUDGET["next"][4:],
                                     "submit": POSTGRES_BUDGET["submit"]})
