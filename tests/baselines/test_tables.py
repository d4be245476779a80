"""Tables 2 and 3 from hand-made run results: mean ± std over seeds, per-task tables, the files written."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from cocotasks.baselines.tables import build_tables, write_tables


def run(row: str, setting: str, seed: int, aps: dict[int, float | None]) -> dict:
    scored = [v for v in aps.values() if v is not None]
    return {"row": row, "setting": setting, "seed": seed, "ap50": {str(t): v for t, v in aps.items()},
            "map50": sum(scored) / len(scored)}


RUNS = [
    run("classifier", "gt", 0, {1: 0.4, 2: 0.6}),      # mAP 0.5
    run("classifier", "gt", 1, {1: 0.6, 2: 0.8}),      # mAP 0.7
    run("classifier", "detections", 0, {1: 0.2, 2: None}),
    run("classifier", "detections", 1, {1: 0.4, 2: None}),
    run("detector", "detections", 0, {1: 0.1, 2: 0.3}),
]


def test_mean_and_sample_std_over_seeds() -> None:
    tables = build_tables(RUNS, ["detector", "classifier"], [1, 2])
    summary = tables.summary.set_index(["row", "setting"])
    assert math.isclose(summary.loc[("classifier", "gt"), "mean"], 0.6)
    assert math.isclose(summary.loc[("classifier", "gt"), "std"], math.sqrt(0.02))
    assert math.isclose(summary.loc[("classifier", "detections"), "mean"], 0.3)
    assert pd.isna(summary.loc[("detector", "detections"), "std"])  # one seed: no spread
    assert summary.loc[("classifier", "gt"), "paper"] == 0.616


def test_paper_layouts_keep_paper_order_and_only_rows_run() -> None:
    tables = build_tables(RUNS, ["classifier", "detector"], [1, 2])
    assert tables.table2["row"].tolist() == ["detector", "classifier"]
    assert tables.table3["row"].tolist() == ["classifier"]
    md = tables.markdown
    assert "| classifier | 0.600 ± 0.141 | 0.616 | 0.300 ± 0.141 | 0.288 |" in md
    assert "| object detector | – | – | 0.200 | 0.206 |" in md


def test_per_task_table_averages_seeds() -> None:
    tables = build_tables(RUNS, ["detector", "classifier"], [1, 2])
    gt = tables.per_task["gt"].set_index("row")
    assert math.isclose(gt.loc["classifier", "1"], 0.5) and math.isclose(gt.loc["classifier", "2"], 0.7)
    assert math.isclose(gt.loc["classifier", "mAP"], 0.6)
    dets = tables.per_task["detections"].set_index("row")
    assert pd.isna(dets.loc["classifier", "2"])  # no preferred object: no AP
    assert math.isclose(dets.loc["classifier", "mAP"], 0.3)


def test_files_in_three_formats_and_a_chart(tmp_path: Path) -> None:
    files = write_tables(build_tables(RUNS, ["detector", "classifier"], [1, 2]), tmp_path)
    names = {p.name for p in files}
    for stem in ("table2", "table3", "per_task_gt", "per_task_detections"):
        assert {f"{stem}.md", f"{stem}.csv", f"{stem}.tex"} <= names
    assert (tmp_path / "benchmark.png").read_bytes()[:4] == b"\x89PNG"
    tex = (tmp_path / "table2.tex").read_text()
    assert r"0.600 $\pm$ 0.141" in tex and r"\toprule" in tex
    csv = pd.read_csv(tmp_path / "table3.csv")
    assert csv.loc[0, "gt_mean"] == 0.6 and csv.loc[0, "gt_paper"] == 0.616
    assert "![ours against the paper](benchmark.png)" in (tmp_path / "report.md").read_text()


def test_mask_figures_beside_the_published_rows() -> None:
    masked = [{**r, "mask_map50": m} for r, m in zip(RUNS[:2], (0.3, 0.5), strict=True)] + RUNS[2:]
    tables = build_tables(masked, ["detector", "classifier"], [1, 2])
    table = tables.masks
    assert table["source"].tolist()[:4] == ["published"] * 4
    assert table.iloc[3][["box_mean", "mask_mean"]].tolist() == [0.598, 0.560]  # CoTDet, released weights
    ours = table[table["source"] == "ours"]
    (gt,) = [r for _, r in ours.iterrows() if r["setting"] == "ground-truth boxes"]  # the classifier's
    assert math.isclose(gt["mask_mean"], 0.4) and math.isclose(gt["mask_std"], math.sqrt(0.02))
    assert ours["mask_mean"].isna().sum() == 2  # runs without masks: no mask figure, not 0
    md = tables.markdown
    assert "| GGNN (Sawatzky et al., CVPR 2019) |" in md and "| published | 0.326 | 0.324 |" in md
