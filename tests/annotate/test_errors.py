"""The API contract of lost sessions and an unwritable database, JSON errors, error pages and huge integers."""

from __future__ import annotations

from urllib.parse import parse_qs, urlsplit

import pytest
from sqlalchemy import event, text

from cocotasks.annotate import views
from cocotasks.annotate.request import CAMPAIGN_KEY
from tests.annotate.conftest import PASSWORD

HUGE = 2**63


def _login_target(response) -> str:
    body = response.get_json()
    assert response.status_code == 401 and body["error"] == "session expired", body
    url = urlsplit(body["login"])
    assert url.path == "/login"
    return parse_qs(url.query)["next"][0]


def test_an_api_call_without_a_session_is_401_with_the_way_back(browser):
    anonymous = browser()
    assert _login_target(anonymous.client.post("/api/next", json={})) == "/"  # no CSRF token: still 401, not 400
    assert _login_target(anonymous.client.get("/api/job/1/101")) == "/review/1/101"
    came_from = anonymous.client.post(
        "/api/submit", json={}, headers={"Referer": "http://localhost/review/10/102"}
    )
    assert _login_target(came_from) == "/review/10/102"
    elsewhere = anonymous.client.post("/api/submit", json={}, headers={"Referer": "http://evil.example/review/1/1"})
    assert _login_target(elsewhere) == "/"


@pytest.mark.parametrize(
    ("target", "expected"),
    [
        ("/review/1/101", "/review/1/101"),
        ("//evil.example/x", "/"),
        ("/\\evil.example", "/"),
        ("https://evil.example/", "/"),
        ("javascript:alert(1)", "/"),
        ("/%0d%0aSet-Cookie:x", "/%0d%0aSet-Cookie:x"),
    ],
)
def test_login_follows_only_a_local_next(browser, target, expected):
    b = browser()
    token = b.page_token("/login")
    response = b.client.post(
        "/login", query_string={"next": target}, data={"name": "alice", "password": PASSWORD, "csrf_token": token}
    )
    assert response.status_code == 302 and response.headers["Location"] == expected


def test_api_errors_are_json(browser):
    alice = browser("alice")
    missing = alice.client.get("/api/nothing-here")
    assert missing.status_code == 404 and missing.get_json() == {"error": "not found"}
    wrong_method = alice.client.get("/api/submit")
    assert wrong_method.status_code == 405 and wrong_method.get_json() == {"error": "method not allowed"}
    assert "POST" in wrong_method.headers["Allow"]
    big = alice.client.post(
        "/api/submit", data=b"[" + b"1," * (1 << 20) + b"1]", content_type="application/json",
        headers={"X-CSRFToken": alice.token},
    )
    assert big.status_code == 413 and big.get_json() == {"error": "request entity too large"}
    no_token = alice.post_json("/api/next", token=False)
    assert no_token.status_code == 400 and no_token.get_json()["error"].startswith("CSRF check failed")


def test_a_crash_is_a_json_500_or_a_plain_page(app, browser, monkeypatch):
    alice = browser("alice")

    def broken(*args, **kwargs):
        raise RuntimeError("secret internals /srv/campaign.db")

    monkeypatch.setattr(views, "lease_next", broken)
    monkeypatch.setattr(views, "my_submissions", broken)
    response = alice.post_json("/api/next")
    assert response.status_code == 500 and response.get_json() == {"error": "internal server error"}
    page = alice.client.get("/jobs")
    assert page.status_code == 500 and page.mimetype == "text/html"
    assert b"secret internals" not in page.data and b"Traceback" not in page.data and b"went wrong" in page.data


def test_html_errors_are_plain_pages(browser):
    alice = browser("alice")
    for path, status in (("/no/such/page", 404), ("/admin/", 403), ("/review/1/999", 404)):
        page = alice.client.get(path)
        assert page.status_code == status and page.mimetype == "text/html"
        assert b"<h1>%d</h1>" % status in page.data


def test_a_bad_min_votes_is_a_plain_message(browser):
    admin = browser("root")
    for value in ("abc", "0", "9", str(HUGE)):
        page = admin.client.post("/admin/export", data={"csrf_token": admin.token, "min_votes": value})
        text_ = page.get_data(as_text=True)
        assert page.status_code == 400, value
        assert "invalid literal" not in text_ and "--min-votes" not in text_ and "between 1 and 5" in text_


def test_integers_beyond_a_database_integer_are_404_or_400(browser, store):
    alice = browser("alice")
    job = alice.next_job()
    task, image = job["task"]["number"], job["image"]["id"]
    assert alice.client.get(f"/image/{HUGE}").status_code == 404
    assert alice.client.get(f"/review/{HUGE}/{image}").status_code == 404
    response = alice.client.get(f"/api/job/{task}/{HUGE * 4}")
    assert response.status_code == 404 and "error" in response.get_json()
    for payload in (
        {"task": HUGE, "image_id": image, "selected": [], "none": True},
        {"task": task, "image_id": HUGE, "selected": [], "none": True},
        {"task": task, "image_id": image, "selected": [HUGE], "none": False},
        {"task": task, "image_id": image, "selected": [-1], "none": False},
    ):
        response = alice.post_json("/api/submit", payload)
        assert response.status_code == 400 and "error" in response.get_json(), payload
    beyond_json = alice.client.post(
        "/api/submit",
        data=f'{{"task": {task}, "image_id": {HUGE * 4}, "selected": [], "none": true}}',
        content_type="application/json",
        headers={"X-CSRFToken": alice.token},
    )
    assert beyond_json.status_code == 400 and "error" in beyond_json.get_json()
    with store.engine.connect() as conn:
        assert conn.execute(text("SELECT COUNT(*) FROM submissions")).scalar() == 0


def test_a_database_that_cannot_be_written_answers_503(app, browser, store):
    alice = browser("alice")
    job = alice.next_job()

    @event.listens_for(app.extensions[CAMPAIGN_KEY].engine, "connect")
    def read_only(dbapi_connection, _record) -> None:
        dbapi_connection.execute("PRAGMA query_only = ON")

    app.extensions[CAMPAIGN_KEY].engine.dispose()  # the pooled connections reconnect, read-only
    payload = {"task": job["task"]["number"], "image_id": job["image"]["id"], "selected": [], "none": True}
    response = alice.post_json("/api/submit", payload)
    assert response.status_code == 503 and response.get_json() == {"error": "database unavailable"}
    assert alice.post_json("/api/next").status_code == 503
    page = alice.client.post("/logout", data={"csrf_token": alice.token})
    assert page.status_code in (302, 503)
    with store.engine.connect() as conn:
        assert conn.execute(text("SELECT COUNT(*) FROM submissions")).scalar() == 0
