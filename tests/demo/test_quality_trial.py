"""The quality-control trial on the small demo world (its truth is known)."""

from __future__ import annotations

from cocotasks.demo.quality_trial import TrialSettings, crowd, majority_curve, run_trial, split_gold, trial_items


def test_trial_rows_on_the_small_world(small_world) -> None:
    settings = TrialSettings(careful=5, unreliable=2, max_annotators_per_item=7, gold_rate=0.1)
    mixed, clean = crowd(settings, 0)
    assert [a.kind for a in mixed] == ["careful"] * 5 + ["random", "contrarian"]
    assert [a.kind for a in clean] == ["careful"] * 7 and clean[:5] == mixed[:5]
    items = trial_items(small_world, settings)
    assert all(item.votes["annotator_1"] == item.clean["annotator_1"] for item in items)  # the same careful people
    assert all(sorted(item.order) == sorted(a.name for a in mixed) for item in items)
    rows = {r.method.split(" (")[0]: r for r in run_trial(items, settings)}
    campaign, gold = split_gold(items, settings)
    assert gold and len(campaign) + len(gold) == len(items)
    assert rows["majority of 5"].votes_per_item == 5.0 and rows["majority of 7"].votes_per_item == 7.0
    assert rows["majority of 5, clean crowd"].accuracy > rows["majority of 5"].accuracy
    assert rows["Dawid–Skene of 5"].accuracy > rows["majority of 5"].accuracy
    # with a target in (0.6, 2/3] only a 3-2 split asks for more, and without one two more votes cannot flip a
    # majority: adaptive 5->7 is exactly as right as a fixed 7, for fewer votes
    adaptive = rows["majority, adaptive 5→7"]
    assert adaptive.accuracy == rows["majority of 7"].accuracy and 5 < adaptive.votes_per_item < 7
    suspended = next(r for r in run_trial(items, settings) if "suspension" in r.method)
    assert "(2 suspended)" in suspended.method  # the random clicker and the contrarian, caught by gold
    assert suspended.accuracy > rows["majority of 5"].accuracy
    curve = majority_curve(items, settings, [3, 5])
    assert curve[1].accuracy == rows["majority of 5"].accuracy and curve[0].votes_per_item == 3.0


def test_accuracy_plot_is_written_atomically_as_the_named_png(tmp_path) -> None:
    from cocotasks.demo.quality_trial import TrialRow
    from cocotasks.pipeline.quality_stage import accuracy_plot

    curve = [TrialRow("majority of 3", 0.8, 3.0), TrialRow("majority of 5", 0.9, 5.0)]
    path = tmp_path / "quality" / "accuracy_vs_votes.png"
    assert accuracy_plot([TrialRow("adaptive", 0.92, 4.5)], curve, path) == path
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in path.parent.iterdir()] == ["accuracy_vs_votes.png"]  # no temporary file left
