"""The task-file checks: the bulk fast path and the item-by-item checks judge every rule alike."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from cocotasks.io.errors import CocoTasksError
from cocotasks.validate import TASK_ANNOTATION_FIELDS, _annotations_pass, _check_annotations, validate_task_data

from .fixtures import image, obj, task_data

SIZES = {1: (100, 80), 2: (60, 50)}
BOX = "expected [x, y, width, height], got"
OUT = "lies outside the"


def _good() -> dict:
    return task_data([obj(7, 1, 62, 10, 5, 20, 1), obj(8, 1, 47, 50, 40, 10, 0), obj(9, 2, 1, 0, 0, 5, 0)],
                     [image(1), image(2, 60, 50)])


def _damage(anns: list, index: int, field: str | None, value: object) -> None:
    """Set ``anns[index][field]`` to ``value`` (``field`` None: replace the annotation; ``value`` DROP: remove it)."""
    if field is None:
        anns[index] = value
    elif value is DROP:
        del anns[index][field]
    else:
        anns[index][field] = value


DROP = object()
# (annotation, field, bad value, the error after "t.json: annotations[i]") for every rule of the checks
BAD = [
    (1, None, [8, 1], ": expected an object, got list"),
    *[(2, key, DROP, f".{key}: missing field") for key in TASK_ANNOTATION_FIELDS],
    (1, "id", [8], ".id: must be a number, got [8]"),
    (1, "id", "8", ".id: must be a number, got '8'"),
    (2, "id", True, ".id: must be a number, got True"),
    (2, "id", 7, ".id: duplicate annotation id 7"),
    (1, "category_id", 2, ".category_id: must be 0 or 1, got 2"),
    (1, "category_id", -1, ".category_id: must be 0 or 1, got -1"),
    (1, "category_id", True, ".category_id: must be 0 or 1, got True"),
    (1, "category_id", "1", ".category_id: must be 0 or 1, got '1'"),
    (1, "category_id", None, ".category_id: must be 0 or 1, got None"),
    (0, "image_id", 3, ".image_id: image 3 is not in images"),
    (0, "image_id", {"id": 1}, ".image_id: must be a number, got {'id': 1}"),
    (0, "image_id", None, ".image_id: must be a number, got None"),
    (2, "bbox", "0 0 5 5", f".bbox: {BOX} '0 0 5 5'"),
    (2, "bbox", [0, 0, 5], f".bbox: {BOX} [0, 0, 5]"),
    (2, "bbox", [0, 0, 5, 5, 5], f".bbox: {BOX} [0, 0, 5, 5, 5]"),
    (2, "bbox", [0, 0, "5", 5], f".bbox: {BOX} [0, 0, '5', 5]"),
    (2, "bbox", [0, 0, None, 5], f".bbox: {BOX} [0, 0, None, 5]"),
    (2, "bbox", [[0, 0], 5, 5], f".bbox: {BOX} [[0, 0], 5, 5]"),
    (2, "bbox", None, f".bbox: {BOX} None"),
    (0, "bbox", [10, 5, -1, 20], f".bbox: box [10, 5, -1, 20] {OUT} 100x80 image"),
    (0, "bbox", [10, 5, 20, -0.5], f".bbox: box [10, 5, 20, -0.5] {OUT} 100x80 image"),
    (0, "bbox", [-1.5, 5, 20, 20], f".bbox: box [-1.5, 5, 20, 20] {OUT} 100x80 image"),
    (0, "bbox", [10, -2, 20, 20], f".bbox: box [10, -2, 20, 20] {OUT} 100x80 image"),
    (0, "bbox", [81.5, 5, 20, 20], f".bbox: box [81.5, 5, 20, 20] {OUT} 100x80 image"),
    (2, "bbox", [0, 40, 5, 11.5], f".bbox: box [0, 40, 5, 11.5] {OUT} 60x50 image"),
    (2, "bbox", [0, 0, 10**30, 5], f".bbox: box [0, 0, {10**30}, 5] {OUT} 60x50 image"),
]
GOOD = [  # edge cases both paths accept
    (0, "bbox", [-1, -1, 20, 20]),  # one pixel of tolerance
    (0, "bbox", [81, 61, 20, 20]),
    (0, "bbox", [10.5, 5.25, 0, 0]),
    (1, "category_id", 1.0),  # 1.0 == 1 among JSON numbers
    (1, "extra", {"kept": True}),
]


def _both_paths(anns: list) -> tuple[bool, str | None]:
    """(the bulk verdict, the item-by-item error or None)."""
    try:
        _check_annotations("t.json", anns, SIZES)
    except CocoTasksError as exc:
        return _annotations_pass(anns, SIZES), str(exc)
    return _annotations_pass(anns, SIZES), None


@pytest.mark.parametrize("index, field, value, message", BAD)
def test_every_bad_annotation_fails_both_paths_with_one_line(index, field, value, message):
    data = _good()
    _damage(data["annotations"], index, field, value)
    passed, error = _both_paths(data["annotations"])
    assert not passed  # the bulk path lets nothing through that the item-by-item check refuses
    assert error == f"t.json: annotations[{index}]{message}" and "\n" not in error
    with pytest.raises(CocoTasksError) as raised:
        validate_task_data(data, "t.json")
    assert str(raised.value) == error


@pytest.mark.parametrize("index, field, value", GOOD)
def test_good_annotations_pass_both_paths(index, field, value):
    data = _good()
    _damage(data["annotations"], index, field, value)
    assert _both_paths(data["annotations"]) == (True, None)
    validate_task_data(data, "t.json")
    assert _both_paths([]) == (True, None)


def test_ids_written_as_floats_are_checked_one_by_one():
    """An id written 7.0 is a JSON number the checks accept; the bulk path leaves such files to the exact
    item-by-item comparison (7.0 is a duplicate of 7)."""
    data = _good()
    _damage(data["annotations"], 0, "image_id", 1.0)
    _damage(data["annotations"], 1, "id", 8.0)
    assert _both_paths(data["annotations"]) == (False, None)
    validate_task_data(data, "t.json")
    _damage(data["annotations"], 2, "id", 7.0)
    assert _both_paths(data["annotations"]) == (False, "t.json: annotations[2].id: duplicate annotation id 7.0")


@pytest.mark.parametrize("index, field, value, message", [
    (1, "id", [2], "images[1].id: must be a number, got [2]"),
    (0, "width", "100", "images[0].width: must be a number, got '100'"),
    (1, "height", None, "images[1].height: must be a number, got None"),
])
def test_bad_image_fields_are_one_line(index, field, value, message):
    data = _good()
    data["images"][index][field] = value
    with pytest.raises(CocoTasksError) as raised:
        validate_task_data(data, "t.json")
    assert str(raised.value) == f"t.json: {message}"


def test_the_paths_agree_on_random_damage():
    """Annotations with random faults of every rule: the bulk verdict is the item-by-item one, and the
    error names the first damaged annotation."""
    rng = np.random.default_rng(11)
    base = [obj(100 + i, 1 + i % 2, 62, 5, 5, 10, i % 2) for i in range(40)]
    faults = [(field, value) for _, field, value, message in BAD  # those bad on any annotation of either image
              if "duplicate" not in message and "60x50" not in message]
    for _ in range(300):
        anns = copy.deepcopy(base)
        damaged = sorted(rng.choice(len(base), rng.integers(0, 4), replace=False).tolist())
        for index in damaged:
            _damage(anns, index, *faults[rng.integers(len(faults))])
        passed, error = _both_paths(anns)
        assert passed == (not damaged) and (error is None) == (not damaged)
        assert not damaged or error.startswith(f"t.json: annotations[{damaged[0]}]")
