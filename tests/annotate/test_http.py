"""The web app over HTTP: login everywhere, CSRF, blind jobs, submission rules, admin-only pages."""

from __future__ import annotations

import io
import zipfile

import pytest
from sqlalchemy import text
from sqlalchemy.exc import OperationalError

from cocotasks.annotate.app import create_app
from cocotasks.io.errors import CocoTasksError


def _selectable(job: dict) -> list[int]:
    return [o["id"] for o in job["objects"] if not o["crowd"]]


def _submit(b, job: dict, selected: list[int], none: bool = False, token: bool = True):
    payload = {"task": job["task"]["number"], "image_id": job["image"]["id"], "selected": selected, "none": none}
    return b.post_json("/api/submit", payload, token=token)


def test_every_route_but_login_needs_a_login(app, browser):
    anonymous = browser()
    for rule in app.url_map.iter_rules():
        if rule.endpoint in ("auth.login", "static", "web.static"):
            continue
        path = rule.build({arg: 1 for arg in rule.arguments}, append_unknown=False)[1]
        method = "POST" if "POST" in rule.methods else "GET"
        response = anonymous.client.open(path, method=method, json={})
        if path.startswith("/api/"):
            assert response.status_code == 401, path  # the session is checked before CSRF
        else:
            assert response.status_code == 302 and "/login" in response.headers["Location"], path
    assert anonymous.client.get("/api/job/1/101").status_code == 401
    assert anonymous.client.get("/login").status_code == 200


def test_wrong_password_is_refused_and_login_needs_csrf(browser):
    b = browser()
    assert b.login("alice", "not the password").status_code == 401
    response = b.client.post("/login", data={"name": "alice", "password": "correct horse battery"})
    assert response.status_code == 400 and b"CSRF" in response.data


def test_login_ignores_offsite_next(browser):
    b = browser()
    token = b.page_token("/login")
    response = b.client.post(
        "/login?next=//evil.example/x", data={"name": "alice", "password": "correct horse battery", "csrf_token": token}
    )
    assert response.headers["Location"] == "/"


def test_api_calls_need_the_csrf_token(browser):
    alice = browser("alice")
    assert alice.post_json("/api/next", token=False).status_code == 400
    job = alice.next_job()
    response = _submit(alice, job, _selectable(job)[:1], token=False)
    assert response.status_code == 400
    assert alice.client.post("/logout").status_code == 400


def test_annotate_page_and_job_with_masks(browser):
    alice = browser("alice")
    page = alice.client.get("/").get_data(as_text=True)
    assert 'id="canvas"' in page and "None suitable" in page and "How to choose" in page
    job = alice.next_job()
    assert job["task"]["prompt"] and job["image"]["width"] == 160
    crowd = [o for o in job["objects"] if o["crowd"]]
    split = [o for o in job["objects"] if len(o["polygons"]) == 2]
    assert len(crowd) == 1 and len(split) == 1 and len(job["objects"]) == 5
    assert all(len(p) >= 6 for o in job["objects"] for p in o["polygons"])  # RLE objects came as polygons
    image = alice.client.get(f"/image/{job['image']['id']}")
    assert image.status_code == 200 and image.data[:2] == b"\xff\xd8"
    assert "private" in image.headers["Cache-Control"] and "public" not in image.headers["Cache-Control"]


def test_submit_idempotent_edit_and_review(browser, store):
    alice = browser("alice")
    job = alice.next_job()
    chosen = _selectable(job)[:2]
    first = _submit(alice, job, chosen)
    second = _submit(alice, job, list(reversed(chosen)))  # double click / retry after a timeout
    assert first.status_code == second.status_code == 200 and first.get_json() == second.get_json()
    key = f"{job['task']['number']}/{job['image']['id']}"
    assert alice.client.get(f"/review/{key}").status_code == 200
    assert alice.client.get(f"/api/job/{key}").get_json()["job"]["submitted"] == {
        "selected": sorted(chosen),
        "none": False,
    }
    assert _submit(alice, job, [], none=True).status_code == 200
    jobs_page = alice.client.get("/jobs").get_data(as_text=True)
    assert "none suitable" in jobs_page and f"/review/{key}" in jobs_page
    with store.engine.connect() as conn:
        assert conn.execute(text("SELECT COUNT(*) FROM submissions")).scalar() == 1
        assert conn.execute(text("SELECT SUM(done_count) FROM items")).scalar() == 1


def test_bad_submissions_are_400_with_nothing_written(browser, store):
    alice = browser("alice")
    job = alice.next_job()
    with store.engine.connect() as conn:
        foreign = conn.execute(
            text("SELECT id FROM objects WHERE image_id <> :i LIMIT 1"), {"i": job["image"]["id"]}
        ).scalar()
    crowd = [o["id"] for o in job["objects"] if o["crowd"]]
    for selected, none in (
        ([foreign], False),
        (crowd, False),
        ([], False),
        (_selectable(job)[:1], True),
        (["1"], False),
    ):
        response = _submit(alice, job, selected, none)
        assert response.status_code == 400, (selected, none)
        assert "error" in response.get_json()
    assert alice.post_json("/api/submit", {"task": "1", "image_id": 101, "selected": [1]}).status_code == 400
    response = alice.client.post(
        "/api/submit", data="not json", headers={"X-CSRFToken": alice.token, "Content-Type": "application/json"}
    )
    assert response.status_code == 400
    with store.engine.connect() as conn:
        assert conn.execute(text("SELECT COUNT(*) FROM submissions")).scalar() == 0


def test_annotators_are_blind_to_each_other(browser):
    alice, bob = browser("alice"), browser("bob")
    job = alice.next_job()
    assert _submit(alice, job, _selectable(job)[:1]).status_code == 200
    key = f"{job['task']['number']}/{job['image']['id']}"
    bob_job = bob.next_job()  # the item alice started is nearest completion: bob gets it, without her votes
    assert f"{bob_job['task']['number']}/{bob_job['image']['id']}" == key
    assert bob_job["submitted"] is None and "alice" not in str(bob_job)
    carol = browser("root")
    assert (
        carol.client.get(f"/api/job/{key}").get_json()["job"]["submitted"] is None
    )  # even the admin's view is his own
    other = f"{job['task']['number']}/{[o for o in (102, 103) if o != job['image']['id']][0]}"
    assert bob.client.get(f"/api/job/{other}").status_code == 404
    assert bob.client.get(f"/review/{other}").status_code == 404
    assert _submit(bob, bob_job, [], none=True).status_code == 200  # bob's answer is his own row
    mine = alice.client.get(f"/api/job/{key}").get_json()["job"]["submitted"]
    assert mine == {"selected": sorted(_selectable(job)[:1]), "none": False}


def test_images_only_for_users_with_a_job_on_them(browser):
    alice, bob = browser("alice"), browser("bob")
    job = alice.next_job()
    image = job["image"]["id"]
    assert alice.client.get(f"/image/{image}").status_code == 200
    assert bob.client.get(f"/image/{image}").status_code == 404
    assert browser("root").client.get(f"/image/{image}").status_code == 200


def test_admin_routes_are_admin_only(browser):
    alice = browser("alice")
    assert alice.client.get("/admin/").status_code == 403
    assert alice.post_json("/admin/export").status_code == 403
    admin = browser("root")
    job = admin.next_job()
    assert _submit(admin, job, _selectable(job)[:1]).status_code == 200
    page = admin.client.get("/admin/").get_data(as_text=True)
    assert "step on something" in page and "alice" in page and "Agreement" in page
    assert "<td>6</td>" in page and "built-in" not in page  # 6 items per task
    assert "0 jobs being worked on" in page
    response = admin.client.post("/admin/export", data={"csrf_token": admin.token, "min_votes": "3"})
    assert response.status_code == 200 and response.mimetype == "application/zip"
    names = zipfile.ZipFile(io.BytesIO(response.data)).namelist()
    assert {"task_1_train.json", "task_10_test.json", "votes_train.json", "completion.csv"} <= set(names)
    assert admin.client.post("/admin/export", data={"min_votes": "3"}).status_code == 400  # no CSRF token


def test_no_job_left_answers_null(browser, store):
    alice = browser("alice")
    while (job := alice.next_job()) is not None:
        assert _submit(alice, job, [], none=True).status_code == 200
    body = alice.post_json("/api/next").get_json()
    assert body == {"job": None, "progress": {"done": 12, "remaining": 0}}


def test_the_app_refuses_to_start_without_a_secret(tmp_path, store, monkeypatch):
    monkeypatch.delenv("COCOTASKS_SECRET_KEY", raising=False)
    with pytest.raises(CocoTasksError, match="no secret key"):
        create_app({"DATABASE_URL": str(tmp_path / "campaign.db"), "INSTANCE_PATH": str(tmp_path / "inst")})
    monkeypatch.setenv("COCOTASKS_SECRET_KEY", "from-env")
    app = create_app({"DATABASE_URL": str(tmp_path / "campaign.db"), "INSTANCE_PATH": str(tmp_path / "inst")})
    assert app.secret_key == "from-env" and not app.debug
    monkeypatch.delenv("COCOTASKS_SECRET_KEY")
    (tmp_path / "inst2").mkdir()
    (tmp_path / "inst2" / "config.py").write_text("SECRET_KEY = 'from-instance'\n")
    app = create_app({"DATABASE_URL": str(tmp_path / "campaign.db"), "INSTANCE_PATH": str(tmp_path / "inst2")})
    assert app.secret_key == "from-instance"


def test_security_headers_and_cookie_flags(browser):
    b = browser()
    token = b.page_token("/login")
    response = b.client.post("/login", data={"name": "alice", "password": "correct horse battery", "csrf_token": token})
    cookie = response.headers["Set-Cookie"]
    assert "HttpOnly" in cookie and "SameSite=Lax" in cookie
    assert "script-src 'self'" in response.headers["Content-Security-Policy"]


def test_a_submit_asking_for_the_next_job_leases_it_in_the_same_request(browser, store):
    """One request a job: ``"next": true`` answers the result and the job /api/next would have given (leased), to the
    last one (``job`` null with the progress); a refused submission leases nothing."""
    alice = browser("alice")
    job, seen = alice.next_job(), []
    bad = {"task": job["task"]["number"], "image_id": job["image"]["id"], "selected": [10**9], "none": False,
           "next": True}
    assert alice.post_json("/api/submit", bad).status_code == 400
    assert alice.next_job() == job  # still its lease: nothing else was leased
    while job is not None:
        seen.append((job["task"]["number"], job["image"]["id"]))
        payload = {"task": seen[-1][0], "image_id": seen[-1][1], "selected": [], "none": True, "next": True}
        answer = alice.post_json("/api/submit", payload).get_json()
        assert answer["result"] == {"task": seen[-1][0], "image_id": seen[-1][1], "selected": [], "none": True}
        job = answer["job"]
        if job is not None:
            assert alice.next_job() == job  # the same job again: the answer's was leased
    assert answer == {"result": answer["result"], "job": None, "progress": {"done": 12, "remaining": 0}}
    assert len(set(seen)) == len(seen) == 12
    with store.engine.connect() as conn:
        assert conn.execute(text("SELECT COUNT(*) FROM submissions")).scalar() == 12
        assert conn.execute(text("SELECT COUNT(*) FROM leases")).scalar() == 0


def test_a_stored_vote_whose_next_lease_fails_answers_the_result_alone(browser, store, monkeypatch):
    """The vote is committed before the next lease is sought: a database failure in the lease leaves the vote and
    answers 200 without ``job`` (the page then asks /api/next)."""
    alice = browser("alice")
    job = alice.next_job()

    def unavailable(*_args, **_kwargs):
        raise OperationalError("SELECT", {}, Exception("database is locked"))

    monkeypatch.setattr("cocotasks.annotate.views.next_job_json", unavailable)
    payload = {"task": job["task"]["number"], "image_id": job["image"]["id"], "selected": [], "none": True,
               "next": True}
    response = alice.post_json("/api/submit", payload)
    assert response.status_code == 200
    assert response.get_json() == {"result": {"task": payload["task"], "image_id": payload["image_id"],
                                              "selected": [], "none": True}}
    with store.engine.connect() as conn:
        assert conn.execute(text("SELECT COUNT(*) FROM submissions")).scalar() == 1
    monkeypatch.undo()
    following = alice.next_job()
    assert (following["task"]["number"], following["image"]["id"]) != (payload["task"], payload["image_id"])
