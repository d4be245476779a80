"""Stop when confident in the campaign server: the settle decision, the queue over HTTP, refits, status, the CLI."""

from __future__ import annotations

import time

import numpy as np
import pytest
from click.testing import CliRunner

from cocotasks.annotate.accounts import add_user
from cocotasks.annotate.annotate_cli import annotate
from cocotasks.annotate.app import create_app
from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.db import read_tx, sql, write_tx
from cocotasks.annotate.export import campaign_report, export_campaign
from cocotasks.annotate.refit import reconcile, refit
from cocotasks.annotate.schema import HELD_OUT
from cocotasks.annotate.submissions import (
    campaign_table,
    campaign_votes,
    decode,
    encode,
    recount_items_of,
    save_model,
    set_redundancy,
    settled,
    stored_model,
)
from cocotasks.io.errors import CocoTasksError
from cocotasks.io.task_files import read_task_file
from cocotasks.stopping import PRIOR_MODEL, AnnotatorModel, StopRule, confusion
from cocotasks.vote_table import expand_ballots
from tests.annotate.conftest import PASSWORD, Browser, import_world


def _model(**annotators: tuple[float, float]) -> AnnotatorModel:
    return AnnotatorModel(tuple(annotators), np.array([confusion(*a) for a in annotators.values()]),
                          np.array([0.5, 0.5]), confusion(0.6, 0.6), 100)


def _item(*ballots: tuple[str, list[int]]):
    """One (task 1, image 7) item with objects 1 and 2, and the ballots (annotator, chosen objects) on it."""
    return expand_ballots([1] * len(ballots), [7] * len(ballots), [n for n, _ in ballots], [c for _, c in ballots],
                          {7: [1, 2]})


def test_two_careful_annotators_who_agree_settle_an_item_at_k():
    # accuracy 0.9: each agreeing vote multiplies the odds by 9; two make 81, p = 81/82 = 0.9878
    model, votes = _model(a=(0.9, 0.9), b=(0.9, 0.9)), _item(("a", [1]), ("b", [1]))
    assert settled(votes, 2, model, StopRule(2, 5, 0.95))
    assert not settled(votes, 2, model, StopRule(2, 5, 0.99))  # 0.9878 < 0.99
    assert not settled(votes, 2, model, StopRule(3, 5, 0.95))  # below K
    assert not settled(_item(("a", [1]), ("b", [2])), 2, model, StopRule(2, 5, 0.6))  # 1-1 on both: p = 0.5


def test_every_object_must_be_confident_and_unknown_annotators_vote_with_the_pooled_matrix():
    # a, b: sensitivity 0.8, specificity 0.95: a 1 multiplies the odds by 0.8/0.05 = 16, a 0 by 0.2/0.95.
    # Both choose object 1: odds 256 (p = 0.9961); both leave object 2: odds 0.0443 (p(not) = 0.9576)
    model = _model(a=(0.8, 0.95), b=(0.8, 0.95))
    votes = _item(("a", [1]), ("b", [1]))
    assert settled(votes, 2, model, StopRule(2, 5, 0.95))
    assert not settled(votes, 2, model, StopRule(2, 5, 0.96))  # object 2 holds it back, though object 1 passes
    # a newcomer votes with the pooled 0.6/0.6: object 1 odds 16 × 1.5 = 24 (p = 0.96), object 2
    # 0.2/0.95 × 0.4/0.6 = 0.1404 (p(not) = 0.877)
    mixed = _item(("a", [1]), ("newcomer", [1]))
    assert settled(mixed, 2, model, StopRule(2, 5, 0.87))
    assert not settled(mixed, 2, model, StopRule(2, 5, 0.88))


def test_a_stored_model_reads_back_as_it_was(store):
    model = _model(a=(0.8, 0.95), b=(0.7, 0.6))
    assert stored_model(store.engine.connect()).model is PRIOR_MODEL
    with write_tx(store.engine) as conn:
        save_model(conn, model, 12)
    with read_tx(store.engine) as conn:
        back = stored_model(conn)
    assert back.ballots == 12 and encode(back.model) == encode(model) and decode(encode(model)).names == ("a", "b")


def _campaign(tmp_path, world, level: float, most: int = 4, k: int = 2, url: str | None = None):
    """A K = 2 campaign (at ``url``, default an SQLite file) with the stop rule on, and its app (refits by hand:
    no thread)."""
    path = url or str(tmp_path / "stop.db")
    store = Campaign.create(path, annotators_per_item=k)
    import_world(store, world)
    for n in range(1, 7):
        add_user(store.engine, f"ann{n}", "annotator", PASSWORD)
    set_redundancy(store.engine, k, most, None, level)
    app = create_app({"DATABASE_URL": path, "SECRET_KEY": "test", "INSTANCE_PATH": str(tmp_path / "instance"),
                      "REFIT_CHECK_SECONDS": 0})
    return store, app


def _annotate(app, name: str, picks) -> int:
    """``name`` does jobs over HTTP until none is left, choosing ``picks(selectable ids)``; returns the jobs."""
    client = Browser(app.test_client())
    assert client.login(name).status_code == 302
    jobs = 0
    while (job := client.next_job()) is not None:
        ids = [o["id"] for o in job["objects"] if not o["crowd"]]
        chosen = picks(ids)
        response = client.post_json("/api/submit", {"task": job["task"]["number"], "image_id": job["image"]["id"],
                                                    "selected": chosen, "none": not chosen})
        assert response.status_code == 200, response.get_data(as_text=True)
        jobs += 1
    return jobs


def _votes_per_item(store) -> list[int]:
    with read_tx(store.engine) as conn:
        return conn.execute(sql("SELECT done_count FROM items ORDER BY id")).scalars().all()


def test_over_http_careful_annotators_who_agree_settle_items_at_k(tmp_path, world):
    store, app = _campaign(tmp_path, world, 0.95)
    # before the first fit the prior model (accuracy 0.9): 2 agreeing votes on every object give 0.9878 >= 0.95
    assert [_annotate(app, f"ann{n}", lambda ids: ids[:1]) for n in (1, 2, 3)] == [12, 12, 0]
    assert _votes_per_item(store) == [2] * 12
    states = campaign_report(store)["states"]
    assert (states["settled"], states["open"], states["at the cap"]) == (12, 0, 0)
    export_campaign(store, tmp_path / "out", aggregate="dawid-skene")  # --min-votes 3 > K = 2 counts no votes here
    chosen = [a["category_id"] for a in read_task_file(tmp_path / "out" / "task_1_train.json")["annotations"]
              if not a["iscrowd"]]
    assert chosen[:4] == [1, 0, 0, 0]  # the first object of each image, as both chose
    store.close()


def test_over_http_items_reach_m_when_careful_annotators_disagree(tmp_path, world):
    store, app = _campaign(tmp_path, world, 0.95)
    # 1-1 (p 0.5), then 2-1 (odds 9, p 0.9 < 0.95): one more each time, up to M = 4
    jobs = [_annotate(app, f"ann{n}", lambda ids, n=n: ids[:1] if n % 2 else ids[1:2]) for n in range(1, 7)]
    assert jobs == [12, 12, 12, 12, 0, 0]
    assert _votes_per_item(store) == [4] * 12
    report = campaign_report(store)
    assert (report["budget"]["spent"], report["budget"]["budget"]) == (48, 48)
    assert (report["states"]["settled"], report["states"]["at the cap"]) == (0, 12)
    store.close()


def test_a_refit_stores_the_model_and_reopens_what_it_unsettles(tmp_path, world):
    store, app = _campaign(tmp_path, world, 0.95, most=3)
    assert [_annotate(app, f"ann{n}", lambda ids: ids[:1]) for n in (1, 2)] == [12, 12]
    assert refit(store.engine) is None  # 96 counted votes: not yet due (every 500)
    done = refit(store.engine, every=50)
    assert done is not None and done["votes"] == 96 and (done["reopened"], done["closed"]) == (0, 0)
    with read_tx(store.engine) as conn:
        assert stored_model(conn).model.names == ("ann1", "ann2") and stored_model(conn).ballots == 24
        table = campaign_table(campaign_votes(conn)).counted()
    assert refit(store.engine, every=50) is None  # no new submission
    # a model that trusts nobody (accuracy 0.6: odds 1.5² = 2.25, p = 0.69) unsettles every item: each reopens
    rule = StopRule(2, 3, 0.95)
    with write_tx(store.engine) as conn:
        assert reconcile(conn, table, _model(ann1=(0.6, 0.6), ann2=(0.6, 0.6)), rule) == (12, 0)
    assert _annotate(app, "ann3", lambda ids: ids[:1]) == 12
    assert _votes_per_item(store) == [3] * 12  # M = 3
    store.close()


def test_a_refit_closes_an_item_it_settles_while_it_waits(tmp_path, world):
    store, app = _campaign(tmp_path, world, 0.95)
    jobs = [_annotate(app, f"ann{n}", lambda ids, n=n: ids[:1] if n == 1 else ids[:2]) for n in (1, 2)]
    assert jobs == [12, 12]  # object 2 split 1-1: every item waits for a third annotator
    assert campaign_report(store)["states"]["open"] == 12
    with read_tx(store.engine) as conn:
        table = campaign_table(campaign_votes(conn)).counted()
    # ann2 perfect (odds 1e6 either way): every object is sure: each item leaves the queue
    trusted = _model(ann1=(0.6, 0.6), ann2=(0.999999, 0.999999))
    with write_tx(store.engine) as conn:
        assert reconcile(conn, table, trusted, StopRule(2, 4, 0.95)) == (0, 12)
    assert _annotate(app, "ann3", lambda ids: ids[:1]) == 0
    store.close()


def test_a_refit_another_process_holds_is_left_to_it(tmp_path, world):
    store, app = _campaign(tmp_path, world, 0.95)
    _annotate(app, "ann1", lambda ids: ids[:1])
    with write_tx(store.engine) as conn:  # another server's claim, a minute from running out
        conn.execute(sql("INSERT INTO counters (name, value) VALUES ('refit_claim', :u)"), {"u": int(time.time()) + 60})
    assert refit(store.engine, every=10) is None
    with write_tx(store.engine) as conn:  # it ran out
        conn.execute(sql("UPDATE counters SET value = :u WHERE name = 'refit_claim'"), {"u": int(time.time()) - 1})
    assert refit(store.engine, every=10)["votes"] == 48
    assert refit(store.engine, every=10, force=True)["votes"] == 48  # released by the refit that took it
    store.close()


@pytest.mark.postgres
def test_on_postgres_items_settle_at_k_or_reach_m_and_a_refit_moves_them(tmp_path, world, pg_url):
    store, app = _campaign(tmp_path, world, 0.95, most=3, url=pg_url)
    assert [_annotate(app, f"ann{n}", lambda ids, n=n: ids[:1] if n == 1 else ids[:2]) for n in (1, 2)] == [12, 12]
    assert _annotate(app, "ann3", lambda ids: ids[:1]) == 12  # 2-1 on object 2 (p 0.9): one more, up to M = 3
    assert _votes_per_item(store) == [3] * 12
    assert [_annotate(app, f"ann{n}", lambda ids: ids[:1]) for n in (4, 5)] == [0, 0]
    done = refit(store.engine, every=50)
    assert done is not None and done["votes"] == 144 and campaign_report(store)["states"]["open"] == 0
    store.close()


def test_the_server_refits_in_a_thread_of_its_own(tmp_path, world):
    store, _ = _campaign(tmp_path, world, 0.95)
    app = create_app({"DATABASE_URL": str(tmp_path / "stop.db"), "SECRET_KEY": "test",
                      "INSTANCE_PATH": str(tmp_path / "instance"), "REFIT_CHECK_SECONDS": 0.05,
                      "REFIT_EVERY_VOTES": 40})
    _annotate(app, "ann1", lambda ids: ids[:1])
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        with read_tx(store.engine) as conn:
            if stored_model(conn).model.votes:
                break
        time.sleep(0.05)
    with read_tx(store.engine) as conn:
        assert stored_model(conn).model.votes in (40, 44, 48)  # at least 40 votes (of 12 ballots × 4 objects)
    store.close()


def test_cli_init_and_status_with_the_stop_rule(tmp_path, world):
    db = str(tmp_path / "cli.db")
    runner = CliRunner()
    result = runner.invoke(annotate, ["init", "--db", db, "--annotators-per-item", "2",
                                      "--max-annotators-per-item", "7", "--stop-confidence", "0.99"])
    assert result.exit_code == 0, result.output
    assert "adaptive redundancy stop when confident: 2 to 7 annotators, settled at 0.99" in result.output
    import_world(Campaign.open(db), world)
    result = runner.invoke(annotate, ["status", "--db", db])
    assert "votes spent 0 of a budget of 84 (12 items × 7; 24 at K)" in result.output
    assert "stop when confident at 0.99 (the prior model, no fit yet): 0 items settled, 12 open, 0 at the cap" in (
        result.output)
    result = runner.invoke(annotate, ["init", "--db", db, "--agreement-target", "0.65"])
    assert result.exit_code != 0 and "two rules for one thing" in str(result.exception)
    result = runner.invoke(annotate, ["init", "--db", db, "--stop-confidence", "0.4"])
    assert result.exit_code != 0 and "between 0.5 and 1, got 0.4" in str(result.exception)
    with pytest.raises(CocoTasksError, match="two rules"):
        set_redundancy(Campaign.open(db).engine, 2, None, 0.7, None)


def test_a_held_out_annotators_votes_do_not_move_the_settle_decision(tmp_path, world):
    store, app = _campaign(tmp_path, world, 0.95)
    assert _annotate(app, "ann3", lambda ids: ids[1:2]) == 12  # one vote on each item, then qualification fails
    with write_tx(store.engine) as conn:
        conn.execute(sql("UPDATE users SET suspended = :h WHERE name = 'ann3'"), {"h": HELD_OUT})
        ann3 = conn.execute(sql("SELECT id FROM users WHERE name = 'ann3'")).scalar_one()
        assert recount_items_of(conn, ann3) == 12
    assert _votes_per_item(store) == [0] * 12
    # ann1 and ann2 agree: 2-0 on every object, p = 81/82 = 0.9878 >= 0.95, settled at K. Had ann3's vote
    # counted, object 1 would be 2-1 (odds 9, p 0.9 < 0.95) and every item would get a third annotator
    assert [_annotate(app, f"ann{n}", lambda ids: ids[:1]) for n in (1, 2, 4)] == [12, 12, 0]
    assert _votes_per_item(store) == [2] * 12 and campaign_report(store)["states"]["settled"] == 12
    done = refit(store.engine, force=True)  # the refit reads the counted votes only: ann1's and ann2's 96
    assert done["votes"] == 96 and (done["reopened"], done["closed"]) == (0, 0)
    store.close()
