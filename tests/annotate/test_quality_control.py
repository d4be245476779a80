"""Quality control in the campaign: suspension, adaptive redundancy, gold items, Dawid–Skene export."""

from __future__ import annotations

import orjson
import pytest
from click.testing import CliRunner

from cocotasks.annotate.accounts import add_annotators, add_user, authenticate
from cocotasks.annotate.annotate_cli import annotate
from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.campaign_quality import campaign_quality
from cocotasks.annotate.db import read_tx, sql
from cocotasks.annotate.export import campaign_report, campaign_votes, export_campaign
from cocotasks.annotate.gold_import import import_gold
from cocotasks.annotate.sessions import session_user, start_session
from cocotasks.annotate.submissions import set_redundancy, submit
from cocotasks.annotate.suspension import set_suspended
from cocotasks.io.errors import CocoTasksError
from cocotasks.io.jsonio import load_json
from cocotasks.io.task_files import build_task_data, read_task_file, task_file_path, write_task_file
from cocotasks.io.votes import read_votes
from tests.annotate.conftest import PASSWORD, import_world, lease, selectable


def _work(store, user, picks) -> list:
    """``user`` takes jobs until none is left, choosing ``picks(selectable ids)``; returns the items done."""
    done = []
    while (item := lease(store, user.id)) is not None:
        chosen = picks(selectable(store, item))
        submit(store, user.id, item.task, item.image_id, chosen, not chosen)
        done.append(item)
    return done


def _votes_per_item(store) -> list[int]:
    with read_tx(store.engine) as conn:
        return conn.execute(sql("SELECT done_count FROM items WHERE split <> 'gold' ORDER BY id")).scalars().all()


def test_a_suspended_annotators_items_are_served_again(store, tmp_path):
    eve = add_user(store.engine, "eve", "annotator", PASSWORD)
    assert len(_work(store, eve, lambda ids: ids[:1])) == 12
    others = add_annotators(store.engine, 4, prefix="sim")
    for user in others:
        _work(store, user, lambda ids: ids[1:2])
    late = add_user(store.engine, "late", "annotator")
    assert lease(store, late.id) is None  # every item has its 5
    times = store.session_idle_seconds, store.session_lifetime_seconds
    session = start_session(store.engine, eve.id, *times)
    assert set_suspended(store.engine, "eve", True) == 12
    assert authenticate(store.engine, "eve", PASSWORD) is None and session_user(store.engine, session, *times) is None
    assert _votes_per_item(store) == [4] * 12
    assert len(_work(store, late, lambda ids: ids[2:3])) == 12  # every one of eve's items, re-served
    assert _votes_per_item(store) == [5] * 12
    export_campaign(store, tmp_path / "out")
    votes = read_votes(tmp_path / "out" / "votes_train.json")
    assert all("eve" not in ballots and "late" in ballots for images in votes.values() for ballots in images.values())
    soft = load_json(tmp_path / "out" / "soft_labels_train.json")
    first = next(iter(next(iter(soft.values())).values()))
    assert list(first.values()) == [0.0, 0.8, 0.2, 0.0]  # sim1-4 chose the second object, late the third
    set_suspended(store.engine, "eve", False)
    assert authenticate(store.engine, "eve", PASSWORD) is not None and _votes_per_item(store) == [6] * 12
    with pytest.raises(CocoTasksError, match="no user named 'nobody'"):
        set_suspended(store.engine, "nobody", True)


def _campaign(tmp_path, world, k: int) -> Campaign:
    campaign = Campaign.create(str(tmp_path / "adaptive.db"), annotators_per_item=k)
    import_world(campaign, world)
    return campaign


def test_the_adaptive_queue_never_exceeds_m(tmp_path, world):
    store = _campaign(tmp_path, world, k=3)
    assert set_redundancy(store.engine, 3, 5, 0.7) == (5, 0.7)
    users = add_annotators(store.engine, 8)
    # annotators take turns choosing the first object or not: 2-1 after 3 votes (share 0.67 < 0.7: one more),
    # 2-2 after 4 (one more), 3-2 after 5 = M: the queue stops there
    counts = [len(_work(store, user, lambda ids, n=n: ids[:1] if n % 2 == 0 else [])) for n, user in enumerate(users)]
    assert counts == [12, 12, 12, 12, 12, 0, 0, 0]
    assert _votes_per_item(store) == [5] * 12
    budget = campaign_report(store)["budget"]
    assert (budget["spent"], budget["budget"], budget["base"]) == (60, 60, 36)
    with pytest.raises(CocoTasksError, match="at least K"):
        set_redundancy(store.engine, 3, 2, None)
    store.close()


def test_settled_items_get_no_more_annotators(tmp_path, world):
    store = _campaign(tmp_path, world, k=3)
    set_redundancy(store.engine, 3, 5, 0.7)
    users = add_annotators(store.engine, 4)
    assert [len(_work(store, u, lambda ids: ids[:1])) for u in users] == [12, 12, 12, 0]  # 3-0 is settled
    assert _votes_per_item(store) == [3] * 12
    store.close()


def _gold_files(world, folder):
    """Task 5 on images 101 and 102 (not campaign items): the first object of each preferred."""
    instances = load_json(world / "instances.json")
    images = [i for i in instances["images"] if i["id"] in (101, 102)]
    anns = [a for a in instances["annotations"] if a["image_id"] in (101, 102)]
    firsts = {min(a["id"] for a in anns if a["image_id"] == i["id"]) for i in images}
    write_task_file(task_file_path(folder, 5, "test"), build_task_data(images, anns, {a: 1 for a in firsts}))
    return firsts


def test_gold_items_are_served_at_the_rate_scored_and_never_exported(store, world, tmp_path):
    _gold_files(world, tmp_path / "gold")
    assert import_gold(store.engine, tmp_path / "gold", rate=0.25) == {"gold items": 2, "answers": 8, "images": 0}
    right = add_user(store.engine, "right", "annotator")
    served = _work(store, right, lambda ids: ids[:1])
    # gold is due while gold jobs < 0.25 × (jobs + 1): the 1st and the 5th job, then the pool is empty
    assert [n for n, item in enumerate(served) if item.task == 5] == [0, 4] and len(served) == 14
    wrong = add_user(store.engine, "wrong", "annotator")
    _work(store, wrong, lambda ids: ids[1:])
    export_campaign(store, tmp_path / "out")
    out = tmp_path / "out"
    assert not list(out.glob("task_5_*")) and not list(out.glob("*gold*"))
    for name in ("votes_train.json", "votes_test.json", "soft_labels_train.json", "soft_labels_test.json"):
        assert "5" not in load_json(out / name)
    assert all(r.split(",")[0] != "5" for r in (out / "completion.csv").read_text().splitlines())
    quality = campaign_quality(store.engine).set_index("annotator")
    assert quality.loc["right", "gold_accuracy"] == 1.0 and quality.loc["right", "jobs"] == 12
    assert quality.loc["wrong", "gold_accuracy"] == 0.0  # picks every object but the preferred one
    with pytest.raises(CocoTasksError, match="task 1 image 101 is a campaign item"):
        write_task_file(task_file_path(tmp_path / "clash", 1, "train"),
                        read_task_file(tmp_path / "gold" / "task_5_test.json"))
        import_gold(store.engine, tmp_path / "clash")


def test_dawid_skene_export_outvotes_a_contrarian_majority(store, tmp_path):
    # three careful annotators choose the first object; a second pair of contrarians chooses the rest.
    # Dawid–Skene, fitted once over all 12 items, learns who is careful from the objects they agree on
    careful = add_annotators(store.engine, 3, prefix="careful")
    for user in careful:
        _work(store, user, lambda ids: ids[:1])
    for user in add_annotators(store.engine, 2, prefix="contrary"):
        _work(store, user, lambda ids: ids[1:])
    export_campaign(store, tmp_path / "maj")
    export_campaign(store, tmp_path / "ds", aggregate="dawid-skene")
    majority = read_task_file(tmp_path / "maj" / "task_1_train.json")["annotations"]
    ds = read_task_file(tmp_path / "ds" / "task_1_train.json")
    assert [a["category_id"] for a in majority[:5]] == [1, 0, 0, 0, 0]
    assert [a["category_id"] for a in ds["annotations"][:5]] == [1, 0, 0, 0, 0]
    assert ds["info"]["aggregate"] == "dawid-skene"
    soft = orjson.loads((tmp_path / "ds" / "soft_labels_train.json").read_bytes())
    probabilities = [p for images in soft.values() for anns in images.values() for p in anns.values()]
    assert all(p > 0.99 or p < 0.01 for p in probabilities)
    quality = campaign_quality(store.engine).set_index("annotator")
    assert quality.loc["contrary1", "flagged"] and not quality.loc["careful1", "flagged"]
    assert quality.loc["contrary1", "agreement"] == pytest.approx(0.0)


def test_the_report_counts_no_suspended_annotator_in_agreement_whoever_read_the_votes(store):
    for user in add_annotators(store.engine, 3, prefix="careful"):
        _work(store, user, lambda ids: ids[:1])
    _work(store, add_user(store.engine, "contrary", "annotator"), lambda ids: ids[1:])

    def agreements(with_votes: bool) -> list[float]:
        tables = None
        if with_votes:  # as the admin page passes them: suspended annotators' votes included
            with read_tx(store.engine) as conn:
                tables = campaign_votes(conn)
        return [row["agreement"] for row in campaign_report(store, tables)["tasks"]]

    before = agreements(False)
    assert agreements(True) == before and before[0] < 1.0  # the contrarian disagrees with the careful three
    set_suspended(store.engine, "contrary", True)
    assert agreements(False) == agreements(True) == [1.0] * len(before)  # the careful three agree fully


def test_cli_init_quality_suspend_and_status(tmp_path, world, store):
    _work(store, add_user(store.engine, "ann", "annotator"), lambda ids: ids[:1])
    db = str(tmp_path / "campaign.db")
    runner = CliRunner()
    result = runner.invoke(annotate, ["init", "--db", db, "--max-annotators-per-item", "7", "--agreement-target",
                                      "0.65"])
    assert result.exit_code == 0 and "up to 7 below agreement 0.65" in result.output
    result = runner.invoke(annotate, ["quality", "--db", db, "--out", str(tmp_path / "q.csv")])
    assert result.exit_code == 0, result.output
    lines = (tmp_path / "q.csv").read_text().splitlines()
    assert lines[0] == "annotator,jobs,agreement,ds_sensitivity,ds_specificity,gold_accuracy,seconds_per_job,flagged"
    assert lines[1].startswith("ann,12,,") and lines[1].endswith(",false")  # alone: nobody to agree with
    assert "sensitivity + specificity <= 1.2" in runner.invoke(annotate, ["quality", "--help"]).output
    result = runner.invoke(annotate, ["suspend", "--db", db, "ann"])
    assert result.exit_code == 0 and "12 items recounted" in result.output
    result = runner.invoke(annotate, ["status", "--db", db])
    assert "votes spent 12 of a budget of 84 (12 items × 7; 60 at K): 0 on gold, 12 by suspended" in result.output


def test_admin_page_shows_quality_and_suspension_ends_the_session(browser, store):
    alice, bob = browser("alice"), browser("bob")
    for client in (alice, bob):
        job = client.next_job()
        ids = [o["id"] for o in job["objects"] if not o["crowd"]]
        response = client.post_json("/api/submit", {"task": job["task"]["number"], "image_id": job["image"]["id"],
                                                    "selected": ids[:1], "none": False})
        assert response.status_code == 200, response.get_data(as_text=True)
    page = browser("root").client.get("/admin/").get_data(as_text=True)
    assert "Annotator quality" in page and "<td>alice</td><td>1</td>" in page and "Flagged: Dawid–Skene" in page
    set_suspended(store.engine, "alice", True)
    assert alice.post_json("/api/next").status_code == 401
    assert browser().login("alice").status_code != 302  # cannot log in again
    assert bob.post_json("/api/next").status_code == 200


def test_a_refused_export_shows_the_whole_admin_page_with_its_error(browser):
    alice = browser("alice")
    job = alice.next_job()
    ids = [o["id"] for o in job["objects"] if not o["crowd"]]
    response = alice.post_json("/api/submit", {"task": job["task"]["number"], "image_id": job["image"]["id"],
                                               "selected": ids[:1], "none": False})
    assert response.status_code == 200, response.get_data(as_text=True)
    admin = browser("root")
    refused = admin.client.post("/admin/export", data={"csrf_token": admin.token, "min_votes": "0"})
    page = refused.get_data(as_text=True)
    assert refused.status_code == 400 and "Min votes must be a whole number between 1 and" in page
    assert "Annotator quality" in page and "<td>alice</td><td>1</td>" in page and "Flagged: Dawid–Skene" in page


@pytest.mark.postgres
def test_suspension_adaptive_and_gold_on_postgres(pg_url, world, tmp_path):
    store = Campaign.create(pg_url, annotators_per_item=3)
    import_world(store, world)
    set_redundancy(store.engine, 3, 4, 0.7)
    _gold_files(world, tmp_path / "gold")
    import_gold(store.engine, tmp_path / "gold", rate=0.1)
    users = add_annotators(store.engine, 4)
    for n, user in enumerate(users):  # 2-1 after three votes asks for a fourth; 2-2 stops at M = 4
        _work(store, user, lambda ids, n=n: ids[:1] if n % 2 == 0 else [])
    assert _votes_per_item(store) == [4] * 12
    set_suspended(store.engine, "annotator1", True)
    assert _votes_per_item(store) == [3] * 12
    late = add_user(store.engine, "late", "annotator")
    assert len([i for i in _work(store, late, lambda ids: ids[:1]) if i.task != 5]) == 12
    assert _votes_per_item(store) == [4] * 12
    quality = campaign_quality(store.engine).set_index("annotator")
    assert quality.loc["late", "jobs"] == 12 and quality.loc["late", "gold_accuracy"] == 1.0
    store.close()
