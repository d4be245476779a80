"""Table 1 and class priors on the hand-made world, against counts worked out by hand."""

from __future__ import annotations

import pandas as pd
import pytest

from cocotasks.analysis.agreement import agreement_by_task
from cocotasks.analysis.inputs import load_dataset, load_votes
from cocotasks.analysis.table1 import TABLE1_COLUMNS, table1
from cocotasks.class_priors import class_priors


def _row(table: pd.DataFrame, task: object) -> pd.Series:
    return table.set_index("task").loc[task]


def test_table1_counts_by_hand(world):
    annotations, votes = world
    dataset = load_dataset(annotations)
    assert dataset.splits == ["train", "test"] and dataset.tasks == [1, 2]
    agreement = agreement_by_task(load_votes([votes], dataset))
    table = table1(dataset, agreement)
    assert list(table.columns) == TABLE1_COLUMNS
    # task 1 chose chair 1, chair 4, table 5; chairs 1, 2, 4, 6 + table 5; (image 100, chair) is mixed
    one = _row(table, 1)
    assert one["name"] == "step on something"
    assert (one["selected_categories"], one["objects_of_selected_categories"], one["objects_chosen"],
            one["intra_class_differentiations"]) == (2, 5, 3, 2)
    assert one["annotation_consistency"] == pytest.approx((1 + 1 / 3 + 1 + 1 + 1) / 5)
    assert one["fleiss_kappa"] == pytest.approx(0.55)
    assert one["krippendorff_alpha"] == pytest.approx(0.7)
    two = _row(table, 2)
    assert (two["selected_categories"], two["objects_of_selected_categories"], two["objects_chosen"],
            two["intra_class_differentiations"]) == (3, 5, 4, 0)
    assert two[["annotation_consistency", "fleiss_kappa", "krippendorff_alpha"]].isna().all()
    overall = _row(table, "overall")
    assert overall["name"] == "all tasks"
    assert (overall["selected_categories"], overall["objects_of_selected_categories"], overall["objects_chosen"],
            overall["intra_class_differentiations"]) == (4, 10, 7, 2)
    assert overall["annotation_consistency"] == pytest.approx(one["annotation_consistency"])


def test_table1_without_votes_is_not_computable_not_zero(world):
    table = table1(load_dataset(world[0]))
    agreement = table[["annotation_consistency", "fleiss_kappa", "krippendorff_alpha"]]
    assert agreement.isna().all().all()
    assert (table["objects_chosen"] > 0).all()


def test_one_split_only(world):
    table = table1(load_dataset(world[0], ["test"]))
    assert _row(table, 1)["objects_chosen"] == 0 and _row(table, 1)["selected_categories"] == 0
    assert _row(table, 2)["objects_of_selected_categories"] == 1


def test_class_priors_rank_classes_by_preferred_fraction(world):
    priors = class_priors(load_dataset(world[0], ["train"]).objects)
    task1 = priors[priors["task"] == 1]
    assert list(task1["name"]) == ["dining table", "chair", "couch"]
    assert list(task1["instances"]) == [1, 3, 1] and list(task1["preferred"]) == [1, 2, 0]
    assert task1["fraction"].tolist() == pytest.approx([1.0, 2 / 3, 0.0])
    task2 = priors[priors["task"] == 2].set_index("name")
    assert task2.loc["couch", "instances"] == 2 and task2.loc["couch", "fraction"] == pytest.approx(0.5)
