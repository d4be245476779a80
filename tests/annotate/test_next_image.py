"""The next job's picture foreseen in ``/api/next`` (``next_image``, for the page to preload) and who may load it.

A hand case: three items (task 1 on images 101, 102, 103, in that order), two annotators per item.
"""

from __future__ import annotations

import pytest

from cocotasks.annotate.accounts import add_user
from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.importer import import_campaign
from tests.annotate.conftest import PASSWORD
from tests.annotate.world import make_world


@pytest.fixture(scope="module")
def campaign_template(tmp_path_factory) -> str:
    """Task 1 over three images, K = 2, annotators alice, bob and carol."""
    root = tmp_path_factory.mktemp("three")
    make_world(root, images=3, tasks=(1,))
    path = root / "campaign.db"
    store = Campaign.create(str(path), annotators_per_item=2)
    import_campaign(store.engine, [root / "instances.json"], root / "lists", root / "images", progress=False)
    for name in ("alice", "bob", "carol"):
        add_user(store.engine, name, "annotator", PASSWORD)
    store.close()
    return path


def _submit(b, job: dict) -> None:
    chosen = [o["id"] for o in job["objects"] if not o["crowd"]][:1]
    payload = {"task": 1, "image_id": job["image"]["id"], "selected": chosen, "none": False}
    assert b.post_json("/api/submit", payload).status_code == 200


def _status(b, image_id: int) -> int:
    return b.client.get(f"/image/{image_id}").status_code


def test_the_hint_names_the_job_served_next_and_only_it_opens_an_image(browser):
    alice, bob, carol = browser("alice"), browser("bob"), browser("carol")
    first = alice.next_job()
    assert first["image"]["id"] == 101 and first["next_image"] == "/image/102"  # all unstarted: id order
    assert set(first) == {"task", "image", "objects", "submitted", "progress", "next_image"}  # no votes in the hint
    assert _status(alice, 102) == 200  # the foreseen picture may be preloaded
    assert _status(alice, 103) == 404  # another open item's picture may not
    _submit(alice, first)
    assert bob.next_job()["image"]["id"] == 101  # the most loaded item: now full (alice done, bob leased)
    second = alice.next_job()
    assert second["image"]["id"] == 102 and second["next_image"] == "/image/103"  # 101 full and done by her
    assert _status(alice, 103) == 200
    assert _status(alice, 101) == 200  # her own finished job stays open to her (to review it)
    job = carol.next_job()
    assert job["image"]["id"] == 102 and job["next_image"] == "/image/103"  # 102 (alice's lease) before 103
    assert _status(carol, 101) == 404  # full and not hers: never hinted, never shown
    _submit(alice, second)
    third = alice.next_job()
    assert third["image"]["id"] == 103 and third["next_image"] is None  # 101 and 102 done by her: nothing after
    renewed = bob.next_job()  # the same lease, renewed: 102 is full now (alice done, carol leased)
    assert renewed["image"]["id"] == 101 and renewed["next_image"] == "/image/103"
    assert _status(bob, 102) == 404 and _status(bob, 103) == 200


def test_without_a_lease_nothing_is_foreseen(browser):
    alice = browser("alice")
    assert _status(alice, 101) == 404  # no job yet: no hint to preload
