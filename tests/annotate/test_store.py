"""Job leases and submissions in the store: ordering, the K cap, idempotence, validation."""

from __future__ import annotations

import pytest
from sqlalchemy import text

from cocotasks.annotate.accounts import add_annotators, authenticate
from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.queue import progress_of
from cocotasks.annotate.submissions import SubmitError, check_choice, my_submissions, submit, submit_many
from tests.annotate.conftest import lease, selectable


def _choice(store: Campaign, item) -> list[int]:
    return selectable(store, item)[:1]


def _users(store: Campaign, n: int, prefix: str = "sim") -> list[int]:
    return [u.id for u in add_annotators(store.engine, n, prefix=prefix)]


def test_asking_again_returns_the_same_leased_job(store):
    user = _users(store, 1)[0]
    first = lease(store, user)
    again = lease(store, user)
    assert first == again
    assert progress_of(store.engine, user, store.annotators_per_item) == {"done": 0, "remaining": 12}


def test_next_job_prefers_items_nearest_completion(store):
    a, b, c = _users(store, 3)
    job = lease(store, a)
    submit(store, a, job.task, job.image_id, _choice(store, job), False)
    assert lease(store, b) == job
    assert lease(store, c) == job  # the started item is leased by b: c gets the same item (load 2 < K)


def test_no_item_gets_more_than_k_annotators(store):
    users = _users(store, 7)
    first = [lease(store, u) for u in users]
    keys = [(j.task, j.image_id) for j in first]
    assert keys.count(keys[0]) == 5  # five leases on the first item, the next two go elsewhere
    assert keys[5] != keys[0] and keys[6] != keys[0]
    outsider = _users(store, 1, prefix="late")[0]
    task, image = keys[0]
    with pytest.raises(SubmitError) as err:
        submit(store, outsider, task, image, [], True)
    assert err.value.status == 409


def test_an_expired_lease_frees_its_place(store):
    users = _users(store, 10)
    now = 1_000_000.0
    jobs = [lease(store, u, now=now) for u in users[:5]]
    key = (jobs[0].task, jobs[0].image_id)
    later = now + store.lease_seconds + 1
    again = [lease(store, u, now=later) for u in users[5:]]
    assert {(j.task, j.image_id) for j in again} == {key}
    with pytest.raises(SubmitError) as err:  # the five places went to others while the lease was expired
        submit(store, users[0], *key, [], True, now=later + 1)
    assert err.value.status == 409


def test_a_campaign_finishes_with_exactly_k_votes_per_item(store):
    users = _users(store, 6)
    active = list(users)
    while active:
        for u in list(active):
            job = lease(store, u)
            if job is None:
                active.remove(u)
                continue
            submit(store, u, job.task, job.image_id, _choice(store, job), False)
    with store.engine.connect() as conn:
        counts = conn.execute(text("SELECT item_id, COUNT(*) FROM submissions GROUP BY item_id")).all()
        assert conn.execute(text("SELECT COUNT(*) FROM leases")).scalar() == 0
    assert len(counts) == 12 and {n for _, n in counts} == {5}


def test_submit_is_idempotent_and_an_edit_replaces(store):
    user = _users(store, 1)[0]
    job = lease(store, user)
    task, image = job.task, job.image_id
    ids = selectable(store, job)
    first = submit(store, user, task, image, [ids[1], ids[0]], False)
    assert first == submit(store, user, task, image, [ids[0], ids[1]], False)
    assert first["selected"] == sorted(ids[:2])
    submit(store, user, task, image, [], True)
    with store.engine.connect() as conn:
        rows = conn.execute(text("SELECT selected, none_suitable FROM submissions")).all()
        done = conn.execute(text("SELECT SUM(done_count) FROM items")).scalar()
    assert rows == [("[]", 1)] and done == 1
    assert my_submissions(store.engine, user)[0]["none"] is True


def test_objects_of_another_image_or_crowds_are_refused_with_nothing_written(store):
    user = _users(store, 1)[0]
    job = lease(store, user)
    task, image = job.task, job.image_id
    with store.engine.connect() as conn:
        query = text("SELECT id FROM objects WHERE image_id = :i AND iscrowd = 1")
        crowd = list(conn.execute(query, {"i": image}).scalars())
        other = conn.execute(text("SELECT id FROM objects WHERE image_id <> :i LIMIT 1"), {"i": image}).scalar()
    for bad in ([other], crowd, [_choice(store, job)[0], 999999]):
        with pytest.raises(SubmitError) as err:
            submit(store, user, task, image, bad, False)
        assert err.value.status == 400
    with pytest.raises(SubmitError) as err:
        submit(store, user, 5, image, _choice(store, job), False)
    assert err.value.status == 404
    with store.engine.connect() as conn:
        assert conn.execute(text("SELECT COUNT(*) FROM submissions")).scalar() == 0


def test_choice_shape_rules():
    assert check_choice([3, 1, 3], False) == [1, 3]
    assert check_choice([], True) == []
    for selected, none in (([], False), ([1], True), ("1", False), ([True], False), ([1.0], False), ([1], "no")):
        with pytest.raises(SubmitError):
            check_choice(selected, none)


def test_submit_many_is_all_or_nothing(store):
    user = _users(store, 1)[0]
    with store.engine.connect() as conn:
        items = conn.execute(text("SELECT task, image_id FROM items ORDER BY id LIMIT 2")).all()
        obj = {
            i: conn.execute(text("SELECT MIN(id) FROM objects WHERE image_id = :i"), {"i": i}).scalar()
            for _, i in items
        }
    with pytest.raises(SubmitError):
        submit_many(store, user, [(items[0][0], items[0][1], [obj[items[0][1]]]), (items[1][0], items[1][1], [1])])
    assert my_submissions(store.engine, user) == []
    assert submit_many(store, user, [(t, i, [obj[i]]) for t, i in items]) == 2
    assert len(my_submissions(store.engine, user)) == 2


def test_passwords_are_hashed_and_checked(store):
    with store.engine.connect() as conn:
        stored = conn.execute(text("SELECT password_hash FROM users WHERE name = 'alice'")).scalar()
    assert "correct horse" not in stored and stored.startswith(("scrypt:", "pbkdf2:"))
    assert authenticate(store.engine, "alice", "correct horse battery").name == "alice"
    assert authenticate(store.engine, "alice", "wrong password") is None
    add_annotators(store.engine, 1, prefix="sim")
    assert authenticate(store.engine, "sim1", "") is None and authenticate(store.engine, "sim1", "!") is None
