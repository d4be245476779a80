"""The quality-control trial on the small demo world (its truth is known)."""

from __future__ import annotations

import pytest

from cocotasks.demo.quality_trial import TrialSettings, crowd, majority_curve, run_trial, split_gold, trial_items


def test_trial_rows_on_the_small_world(small_world) -> None:
    settings = TrialSettings(careful=5, unreliable=2, max_annotators_per_item=7, gold_rate=0.1)
    mixed, clean = crowd(settings, 0)
    assert [a.kind for a in mixed] == ["careful"] * 5 + ["random", "contrarian"]
    assert [a.kind for a in clean] == ["careful"] * 7 and clean[:5] == mixed[:5]
    items = trial_items(small_world, settings)
    assert all(item.votes["annotator_1"] == item.clean["annotator_1"] for item in items)  # the same careful people
    assert all(sorted(item.order) == sorted(a.name for a in mixed) for item in items)
    trial = run_trial(items, settings)
    rows = {r.method.split(" (")[0]: r for r in trial}
    campaign, gold = split_gold(items, settings)
    assert gold and len(campaign) + len(gold) == len(items)
    assert rows["majority of 5"].votes_per_item == 5.0 and rows["majority of 7"].votes_per_item == 7.0
    assert rows["majority of 5, clean crowd"].accuracy > rows["majority of 5"].accuracy
    assert rows["Dawid–Skene of 5"].accuracy > rows["majority of 5"].accuracy
    # with a target in (0.6, 2/3] only a 3-2 split asks for more, and without one two more votes cannot flip a
    # majority: adaptive 5->7 is exactly as right as a fixed 7, for fewer votes
    adaptive = rows["majority, adaptive 5→7"]
    assert adaptive.accuracy == rows["majority of 7"].accuracy and 5 < adaptive.votes_per_item < 7
    suspended = next(r for r in trial if "suspension" in r.method)
    assert "(2 suspended)" in suspended.method  # the random clicker and the contrarian, caught by gold
    assert suspended.accuracy > rows["majority of 5"].accuracy
    curve = majority_curve(items, settings, [3, 5])
    assert curve[1].accuracy == rows["majority of 5"].accuracy and curve[0].votes_per_item == 3.0


def _gold_items() -> list:
    """Three gold items whose truth "good" votes, "bad" the opposite (bad's clean twin votes the truth)."""
    from cocotasks.demo.quality_trial import TrialItem

    truths = [{100: 1, 101: 0}, {102: 1}, {103: 0, 104: 1}]
    items = []
    for image, truth in enumerate(truths, start=10):
        wrong = {a: 1 - t for a, t in truth.items()}
        items.append(TrialItem(1, image, truth, {"good": truth, "bad": wrong}, {"good": truth, "bad": truth},
                               ["good", "bad"]))
    return items


@pytest.mark.parametrize("rate, served, suspended", [(0.5, 6, {"bad"}), (0.3, 4, set())])
def test_gold_suspension_serves_rate_times_jobs_gold_items_each(rate, served, suspended) -> None:
    """6 jobs each: ⌈0.5 × 6⌉ = 3 gold items each (all three), enough to judge; ⌈0.3 × 6⌉ = 2 are fewer
    than the 3 gold jobs the rule needs."""
    from cocotasks.demo.quality_trial import _suspended_by_gold

    settings = TrialSettings(gold_rate=rate)
    assert _suspended_by_gold(_gold_items(), [["good", "bad"]] * 6, settings, ["bad", "good"]) == (suspended,
                                                                                                   served)


def test_qualification_serves_its_jobs_or_every_gold_item() -> None:
    """The rule's 5 jobs are more than the 3 gold items: each annotator is served all three; only the crowd's
    "bad" fails, not its clean twin."""
    from cocotasks.demo.quality_trial import qualification_held_out

    settings = TrialSettings()
    assert settings.qualification.jobs == 5
    assert qualification_held_out(_gold_items(), ["bad", "good"], settings) == ({"bad"}, 6)
    assert qualification_held_out(_gold_items(), ["bad", "good"], settings, clean=True) == (set(), 6)
    assert qualification_held_out([], ["bad", "good"], settings) == (set(), 0)


def test_accuracy_plot_is_written_atomically_as_the_named_png(tmp_path) -> None:
    from cocotasks.demo.quality_trial import TrialRow
    from cocotasks.pipeline.quality_stage import accuracy_plot

    curve = [TrialRow("majority of 3", 0.8, 3.0), TrialRow("majority of 5", 0.9, 5.0)]
    path = tmp_path / "quality" / "accuracy_vs_votes.png"
    assert accuracy_plot([TrialRow("adaptive", 0.92, 4.5)], curve, path) == path
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in path.parent.iterdir()] == ["accuracy_vs_votes.png"]  # no temporary file left


def test_stop_when_confident_rows_on_the_small_world(small_world) -> None:
    from cocotasks.demo.quality_trial import stopping_rows

    settings = TrialSettings(careful=5, unreliable=2, max_annotators_per_item=7, gold_rate=0.1)
    items = trial_items(small_world, settings)
    rows = stopping_rows(items, settings)
    campaign = split_gold(items, settings)[0]
    by_series: dict[str, list] = {}
    for row in rows:
        by_series.setdefault(row.series, []).append(row)
    assert [r.method for r in by_series["Dawid–Skene of K, clean crowd"]] == [
        f"Dawid–Skene of {n}, clean crowd" for n in (3, 5, 7)]
    assert [r.votes_per_item for r in by_series["Dawid–Skene of K"]] == [3.0, 7.0]
    qualified = by_series["stop when confident, qualification"]
    assert all("(5 gold jobs, pass 0.8; 2 held out)" in r.method for r in qualified)  # the clicker, the contrarian
    for name in ("stop when confident", "stop when confident, clean crowd"):
        line = by_series[name]
        assert [r.method.split(", ")[1] for r in line] == ["C 0.9", "C 0.95", "C 0.99"]
        votes = [r.votes_per_item for r in line]
        assert 2 < votes[0] <= votes[1] <= votes[2] < 7  # a higher C buys more votes
    # nobody of the clean crowd fails qualification: the same campaign, plus 5 gold jobs for each of the 7
    for plain, gold in zip(by_series["stop when confident, clean crowd"],
                           by_series["stop when confident, qualification, clean crowd"], strict=True):
        assert "0 held out" in gold.method and gold.accuracy == plain.accuracy
        assert gold.votes_per_item == pytest.approx(plain.votes_per_item + 5 * 7 / len(campaign))
    # stopping when confident at C 0.99 beats a fixed 3 with fewer votes, on either crowd
    for suffix in ("", ", clean crowd"):
        fixed3, stop99 = by_series["Dawid–Skene of K" + suffix][0], by_series["stop when confident" + suffix][2]
        assert stop99.accuracy > fixed3.accuracy and stop99.votes_per_item < 3.5


def test_the_stage_runs_the_trial_in_two_halves_side_by_side_with_the_rows_in_turn(small_world) -> None:
    from cocotasks.demo.quality_trial import stopping_rows
    from cocotasks.pipeline.quality_stage import trial_rows

    settings = TrialSettings(careful=5, unreliable=2, max_annotators_per_item=7, gold_rate=0.1)
    items = trial_items(small_world, settings)
    in_turn = run_trial(items, settings) + stopping_rows(items, settings)
    rows, curve = trial_rows(small_world, settings)
    assert rows == in_turn and curve == majority_curve(items, settings, [3, 5, 7, 9])
    mixed, clean = stopping_rows(items, settings, crowds=(False,)), stopping_rows(items, settings, crowds=(True,))
    assert mixed + clean == in_turn[-len(mixed) - len(clean):] and all(r.method.endswith("clean crowd") for r in clean)
