"""The hidden preference model: context, attributes, distractors, ties."""

from __future__ import annotations

import math

import pytest

from cocotasks.demo.classes import demo_classes
from cocotasks.demo.preferences import PREFERENCES, Instance, decision_gap, preferred, utility

ALL_TASKS = sorted(PREFERENCES)


def test_step_on_table_only_without_chair() -> None:
    chair, table = Instance("chair", 1.0, "wood"), Instance("dining table", 1.0, "wood")
    assert preferred(1, [table]) == [True]
    assert preferred(1, [chair, table]) == [True, False]


def test_serve_wine_cup_only_without_wine_glass() -> None:
    glass, cup = Instance("wine glass", 1.0, "glass"), Instance("cup", 1.0, "ceramic")
    assert preferred(10, [cup, cup]) == [True, True]
    assert preferred(10, [cup, glass, cup]) == [False, True, False]


def test_attributes_split_a_class() -> None:
    wood, plastic = Instance("chair", 1.0, "wood"), Instance("chair", 1.0, "plastic")
    assert preferred(1, [wood, plastic]) == [True, False]
    assert preferred(1, [plastic]) == [True]
    big, small = Instance("bowl", 1.3, "ceramic"), Instance("bowl", 0.7, "ceramic")
    assert preferred(13, [small, big]) == [False, True]


def test_damaged_container_cannot_hold_water() -> None:
    cracked, whole = Instance("cup", 1.0, "ceramic", "damaged"), Instance("cup", 1.0, "ceramic")
    assert utility(5, cracked) == -math.inf
    assert preferred(5, [cracked]) == [False]
    assert preferred(5, [cracked, whole]) == [False, True]
    # pounding a carpet does not need a whole racket, only a slightly worse one
    damaged = utility(14, Instance("tennis racket", 1.0, "wood", "damaged"))
    assert 0 < damaged < utility(14, Instance("tennis racket", 1.0, "wood"))


@pytest.mark.parametrize("task", ALL_TASKS)
def test_people_animals_and_neutral_things_never_preferred(task: int) -> None:
    never = [c.name for c in demo_classes().values() if c.kind != "tool"]
    assert set(never) >= {"person", "dog", "cat"}
    for name in never:
        alone = Instance(name, 1.0, demo_classes()[name].materials[0][0])
        assert utility(task, alone) == -math.inf
        assert preferred(task, [alone, alone]) == [False, False]


def test_every_task_class_is_a_drawable_tool_and_every_tool_serves_a_task() -> None:
    used = {name for prefs in PREFERENCES.values() for name in prefs.classes}
    tools = {c.name for c in demo_classes().values() if c.kind == "tool"}
    assert used == tools
    for prefs in PREFERENCES.values():
        for name, spec in prefs.classes.items():
            materials = {m for m, _ in demo_classes()[name].materials}
            assert {m for m, _ in spec.materials} <= materials, name


def test_decision_gap_is_distance_to_flip() -> None:
    chair, table = Instance("chair", 1.0, "wood"), Instance("dining table", 1.0, "wood")
    gaps = decision_gap(1, [chair, table, Instance("person", 1.0, "skin")])
    # the chair (1.225) would need to drop to 0.55 - 0.12; the table (0.55) to rise to 1.225 - 0.12
    assert gaps[0] == pytest.approx(1.225 - (0.55 - 0.12))
    assert gaps[1] == pytest.approx((1.225 - 0.12) - 0.55)
    assert gaps[2] == math.inf
    assert decision_gap(1, [table]) == [pytest.approx(0.55)]
