"""The stored count of open items (``progress()`` reads it instead of scanning): kept exact by every write.

Hand case: the fixture world's 12 items (tasks 1 and 10 on six images) at K = 3.
"""

from __future__ import annotations

import pytest

from cocotasks.annotate.accounts import add_annotators
from cocotasks.annotate.audit import audit_campaign
from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.gold_import import import_gold
from cocotasks.annotate.queue import progress_of
from cocotasks.annotate.submissions import set_redundancy, submit_many
from cocotasks.annotate.suspension import set_suspended
from tests.annotate.conftest import import_world
from tests.annotate.test_quality_control import _gold_files


def _open(store: Campaign) -> int:
    stored, counted = audit_campaign(store.engine).open_items
    assert stored == counted
    return stored


def _check_counts(store: Campaign) -> None:
    voters = add_annotators(store.engine, 4, prefix="voter")
    assert _open(store) == 12
    for user in voters[:3]:
        submit_many(store, user.id, [(1, 101, [])])
    assert _open(store) == 11  # (1, 101) has its 3 votes
    assert progress_of(store.engine, voters[0].id, store.annotators_per_item) == {"done": 1, "remaining": 11}
    assert progress_of(store.engine, voters[3].id, store.annotators_per_item) == {"done": 0, "remaining": 11}
    set_suspended(store.engine, "voter1", True)
    assert _open(store) == 12  # 2 counted votes left: open again
    set_suspended(store.engine, "voter1", False)
    assert _open(store) == 11
    set_redundancy(store.engine, 3, 4, 0.9)
    for user, chosen in zip(voters[:3], ([1006], [1006], []), strict=True):  # 2-1 on object 1006: unsettled
        submit_many(store, user.id, [(1, 102, chosen)])
    assert _open(store) == 11  # full at 3 votes, but given a fourth annotator
    submit_many(store, voters[3].id, [(1, 102, [1006])])
    assert _open(store) == 10  # M = 4 reached
    assert progress_of(store.engine, voters[3].id, store.annotators_per_item) == {"done": 1, "remaining": 10}


def test_the_count_follows_votes_suspension_redundancy_gold_and_upgrades(tmp_path, world):
    store = Campaign.create(str(tmp_path / "c.db"), annotators_per_item=3)
    import_world(store, world)
    _check_counts(store)
    _gold_files(world, tmp_path / "gold")
    import_gold(store.engine, tmp_path / "gold", rate=0.1)
    assert _open(store) == 10  # gold items are never counted
    store.close()
    store = Campaign.create(str(tmp_path / "c.db"))  # init on an existing campaign recounts
    assert _open(store) == 10
    store.close()


@pytest.mark.postgres
def test_the_count_on_postgres(pg_url, world):
    store = Campaign.create(pg_url, annotators_per_item=3)
    import_world(store, world)
    _check_counts(store)
    store.close()
