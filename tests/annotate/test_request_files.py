"""How many of annotate's files one request runs through: a request that a reader follows in a few files.

Counted with ``sys.setprofile`` over the Flask test client: every distinct file under ``annotate/`` whose
functions run while ``/api/next`` or ``/api/submit`` is answered (Flask's, SQLAlchemy's and core's not counted).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

import cocotasks.annotate
from cocotasks.annotate.accounts import add_user
from cocotasks.annotate.app import create_app
from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.gold_import import import_gold
from cocotasks.annotate.qualification import set_qualification
from cocotasks.annotate.request import CAMPAIGN_KEY
from cocotasks.annotate.submissions import set_redundancy
from tests.annotate.conftest import PASSWORD, Browser, import_world
from tests.annotate.test_quality_control import _gold_files

ANNOTATE = Path(cocotasks.annotate.__file__).parent
MOST_FILES = 6


def files_run(call) -> set[str]:
    """The annotate files whose functions ran during ``call()``, as paths relative to annotate/."""
    seen: set[str] = set()

    def profile(frame, event, _arg) -> None:
        if event == "call":
            seen.add(frame.f_code.co_filename)

    sys.setprofile(profile)
    try:
        call()
    finally:
        sys.setprofile(None)
    return {str(Path(f).relative_to(ANNOTATE)) for f in seen if Path(f).is_relative_to(ANNOTATE)}


def _next_and_submit(app) -> dict[str, set[str]]:
    """The files bob's next job and its submission run through (alice leased first, so his is a started item)."""
    alice, bob = Browser(app.test_client()), Browser(app.test_client())
    assert alice.login("alice").status_code == 302 and bob.login("bob").status_code == 302
    alice.next_job()
    ran = {"next": files_run(bob.next_job)}
    job = bob.next_job()
    payload = {"task": job["task"]["number"], "image_id": job["image"]["id"], "selected": [], "none": True}
    statuses = []
    ran["submit"] = files_run(lambda: statuses.append(bob.post_json("/api/submit", payload).status_code))
    assert statuses == [200]
    return ran


def test_next_and_submit_each_run_through_at_most_six_annotate_files(app):
    ran = _next_and_submit(app)
    assert {"request.py", "views.py", "queue.py"} <= ran["next"] and "submissions.py" in ran["submit"]
    assert all(len(files) <= MOST_FILES for files in ran.values()), ran


@pytest.mark.parametrize("rule", [(1.0, None), (None, 0.95)], ids=["agreement target", "stop when confident"])
def test_a_vote_closing_an_item_with_adaptive_redundancy_on_stays_within_six_files(tmp_path, world, rule):
    campaign = Campaign.create(str(tmp_path / "campaign.db"), annotators_per_item=1)
    import_world(campaign, world)
    for name in ("alice", "bob"):
        add_user(campaign.engine, name, "annotator", PASSWORD)
    set_redundancy(campaign.engine, 1, 2, *rule)  # a vote that closes an item reads its votes (and the model)
    campaign.close()
    app = create_app({"DATABASE_URL": str(tmp_path / "campaign.db"), "SECRET_KEY": "k",
                      "INSTANCE_PATH": str(tmp_path / "instance"), "REFIT_CHECK_SECONDS": 0})
    try:
        ran = _next_and_submit(app)
    finally:
        app.extensions[CAMPAIGN_KEY].close()
    assert all(len(files) <= MOST_FILES for files in ran.values()), ran


def test_qualification_gold_jobs_and_the_vote_that_holds_an_annotator_out_stay_within_six_files(tmp_path, world):
    campaign = Campaign.create(str(tmp_path / "campaign.db"), annotators_per_item=1)
    import_world(campaign, world)
    add_user(campaign.engine, "alice", "annotator", PASSWORD)
    _gold_files(world, tmp_path / "gold")
    import_gold(campaign.engine, tmp_path / "gold", rate=0.05)
    set_qualification(campaign.engine, 2, 0.8)
    campaign.close()
    app = create_app({"DATABASE_URL": str(tmp_path / "campaign.db"), "SECRET_KEY": "k",
                      "INSTANCE_PATH": str(tmp_path / "instance"), "REFIT_CHECK_SECONDS": 0})
    alice = Browser(app.test_client())
    assert alice.login("alice").status_code == 302
    ran, jobs, statuses = [], [], []
    for _ in range(2):  # two gold jobs answered "none suitable": the second scores 0 and holds her out
        ran.append(files_run(lambda: jobs.append(alice.next_job())))
        payload = {"task": jobs[-1]["task"]["number"], "image_id": jobs[-1]["image"]["id"], "selected": [],
                   "none": True}
        ran.append(files_run(lambda body=payload: statuses.append(alice.post_json("/api/submit", body).status_code)))
    assert [job["task"]["number"] for job in jobs] == [5, 5] and statuses == [200, 200]  # gold (task 5)
    assert alice.next_job() is None  # held out
    app.extensions[CAMPAIGN_KEY].close()
    assert all(len(files) <= MOST_FILES for files in ran), ran
