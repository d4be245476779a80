"""One task's draw: quotas per stratum, the shortfall rule, seeds, and no duplicates."""

from __future__ import annotations

import numpy as np
import pytest

from cocotasks.catalogue import load_catalogue
from cocotasks.io.errors import CocoTasksError
from cocotasks.sampling.draw import sample_task_images
from cocotasks.sampling.strata import classify_images
from tests.sampling.instances_factory import pool_of, strata_world

TASK1 = load_catalogue()[1]


def _pool(several, one_several, single, none):
    return pool_of(strata_world(several, one_several, single, none), "world")


def _classes_of(pool, ids):
    classes = classify_images(pool, TASK1.useful_category_ids)
    return np.bincount(classes[pool.index_of(ids)], minlength=4).tolist()


def test_full_strata_give_exact_quotas():
    pool = _pool(50, 50, 50, 50)
    sample = sample_task_images(pool, TASK1, per_task=100, seed=3)
    figures = {s.name: (s.pool, s.quota, s.carried_in, s.taken, s.shortfall) for s in sample.strata}
    assert figures == {
        "several_categories": (50, 40, 0, 40, 0),
        "one_category_several_instances": (50, 40, 0, 40, 0),
        "single_instance": (50, 10, 0, 10, 0),
        "random": (110, 10, 0, 10, 0),  # every image not drawn yet
    }
    ids = sample.image_ids
    assert ids.size == 100 and np.unique(ids).size == 100 and np.all(np.diff(ids) > 0)
    several, one_several, single, _ = _classes_of(pool, ids)
    # the biased strata give at least their quotas; the 10 random ones may land in any class
    assert several >= 40 and one_several >= 40 and single >= 10
    assert not sample.shortfall_messages()


def test_shortfall_cascades_to_the_next_stratum_and_random_fills_the_rest():
    pool = _pool(several=5, one_several=20, single=3, none=200)
    sample = sample_task_images(pool, TASK1, per_task=100, seed=0)
    figures = {s.name: (s.pool, s.quota, s.carried_in, s.taken, s.shortfall) for s in sample.strata}
    assert figures == {
        "several_categories": (5, 40, 0, 5, 35),  # taken whole, 35 move on
        "one_category_several_instances": (20, 40, 35, 20, 55),
        "single_instance": (3, 10, 55, 3, 62),
        "random": (200, 10, 62, 72, 0),  # 228 - 28 drawn = 200 left
    }
    assert _classes_of(pool, sample.image_ids) == [5, 20, 3, 72]
    messages = sample.shortfall_messages()
    assert len(messages) == 3
    assert messages[0] == (
        "task 1 (step on something): stratum several_categories holds 5 images for a quota of 40; "
        "35 moved to one_category_several_instances"
    )


def test_a_stratum_can_pass_its_whole_quota_on():
    pool = _pool(several=0, one_several=60, single=60, none=10)
    sample = sample_task_images(pool, TASK1, per_task=100, seed=0)
    assert [(s.taken, s.shortfall) for s in sample.strata] == [(0, 40), (60, 20), (30, 0), (10, 0)]


def test_same_seed_same_sample_other_seed_other_sample():
    pool = _pool(300, 300, 300, 300)
    first = sample_task_images(pool, TASK1, 200, seed=7).image_ids
    assert np.array_equal(first, sample_task_images(pool, TASK1, 200, seed=7).image_ids)
    assert not np.array_equal(first, sample_task_images(pool, TASK1, 200, seed=8).image_ids)


def test_tasks_draw_independently():
    pool = _pool(300, 300, 300, 300)
    task13 = load_catalogue()[13]
    a = sample_task_images(pool, TASK1, 200, seed=7).image_ids
    b = sample_task_images(pool, task13, 200, seed=7).image_ids
    assert not np.array_equal(a, b)


def test_whole_pool_sample_uses_every_image_once():
    pool = _pool(4, 4, 4, 4)
    sample = sample_task_images(pool, TASK1, per_task=16, seed=1)
    assert sample.image_ids.tolist() == pool.image_ids.tolist()


def test_pool_smaller_than_per_task_is_an_error():
    with pytest.raises(CocoTasksError, match="pool holds 16 images, fewer than the 17 per task"):
        sample_task_images(_pool(4, 4, 4, 4), TASK1, per_task=17, seed=1)


@pytest.mark.parametrize(("per_task", "seed", "message"), [(0, 1, "--per-task"), (5, -1, "--seed")])
def test_bad_numbers(per_task, seed, message):
    with pytest.raises(CocoTasksError, match=message):
        sample_task_images(_pool(4, 4, 4, 4), TASK1, per_task=per_task, seed=seed)
