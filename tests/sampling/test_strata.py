"""Per-image classes relative to a task, mix parsing and quotas, checked by hand."""

from __future__ import annotations

import pytest

from cocotasks.catalogue import load_catalogue
from cocotasks.io.errors import CocoTasksError
from cocotasks.sampling.strata import (
    IMAGE_CLASSES,
    classify_images,
    parse_mix,
    stratum_quotas,
)
from tests.sampling.instances_factory import BED, BENCH, BOTTLE, CHAIR, COUCH, CUP, PERSON, instances_doc, pool_of


def test_every_image_class_of_task_1():
    task = load_catalogue()[1]  # furniture: chair, couch, bed, dining table, toilet, potted plant
    assert {CHAIR, COUCH, BED} <= task.useful_category_ids and BENCH not in task.useful_category_ids
    objects = {
        1: [CHAIR, COUCH],  # two useful classes
        2: [CHAIR, BED, BED, PERSON],  # two useful classes, more instances
        3: [BED, BED, BED, CUP],  # one useful class, three instances
        4: [CHAIR, PERSON, CUP, BOTTLE],  # one useful instance
        5: [PERSON, CUP, BENCH],  # nothing useful
        6: [(CHAIR, 1), (COUCH, 1)],  # useful objects are crowd regions only
        7: [CHAIR, (CHAIR, 1), (COUCH, 1)],  # one non-crowd useful instance
        8: [BED, (BED, 1)],  # one non-crowd instance: the crowd one does not make it several
        9: [],
    }
    pool = pool_of(instances_doc(objects), "hand-made")
    classes = [IMAGE_CLASSES[c] for c in classify_images(pool, task.useful_category_ids)]
    assert dict(zip(pool.image_ids.tolist(), classes, strict=True)) == {
        1: "several_categories",
        2: "several_categories",
        3: "one_category_several_instances",
        4: "single_instance",
        5: "no_useful_object",
        6: "no_useful_object",
        7: "single_instance",
        8: "single_instance",
        9: "no_useful_object",
    }


@pytest.mark.parametrize(
    ("n", "mix", "expected"),
    [
        (3600, (0.4, 0.4, 0.1, 0.1), [1440, 1440, 360, 360]),
        (900, (0.4, 0.4, 0.1, 0.1), [360, 360, 90, 90]),
        (10, (0.4, 0.4, 0.1, 0.1), [4, 4, 1, 1]),
        # 2.8, 2.8, 0.7, 0.7: floors 2, 2, 0, 0; three left go to the largest remainders, earlier first
        (7, (0.4, 0.4, 0.1, 0.1), [3, 3, 1, 0]),
        (5, (0.0, 0.0, 0.0, 1.0), [0, 0, 0, 5]),
        (3, (1 / 3, 1 / 3, 1 / 3, 0.0), [1, 1, 1, 0]),
    ],
)
def test_quotas_by_largest_remainder(n, mix, expected):
    assert stratum_quotas(n, mix) == expected
    assert sum(stratum_quotas(n, mix)) == n


def test_parse_mix():
    assert parse_mix("0.4,0.4,0.1,0.1") == (0.4, 0.4, 0.1, 0.1)
    assert parse_mix(" 0.25, 0.25 ,0.25,0.25") == (0.25, 0.25, 0.25, 0.25)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("0.4,0.4,0.1,0.2", "must sum to 1"),
        ("0.5,0.5", "expected 4 shares"),
        ("0.4,0.4,x,0.1", "four comma-separated numbers"),
        ("1.2,-0.2,0,0", "non-negative"),
        ("nan,0,0,1", "finite"),
    ],
)
def test_bad_mix_is_a_one_line_error(text, message):
    with pytest.raises(CocoTasksError, match=message) as info:
        parse_mix(text)
    assert str(info.value).startswith("--mix: ")
