"""Benchmark results as the paper's Tables 2 and 3 (mean ± std over seeds beside the paper's figures),
per-task AP tables, in Markdown, CSV and LaTeX, and a bar chart of ours against the paper."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from cocotasks.baselines.rows import (
    DETECTIONS,
    ROWS,
    SETTING_LABELS,
    TABLE2_ROWS,
    TABLE3_ROWS,
    ordered_settings,
    paper_figure,
    setting_label,
)
from cocotasks.io.atomic import atomic_path, write_text_atomic
from cocotasks.text_tables import latex_table, markdown_table

DASH = "–"
TABLE_TITLES = {"table2": "Table 2: comparison to baselines, mAP@0.5",
                "table3": "Table 3: ablations, mAP@0.5",
                "masks": "Box and mask mAP@0.5, beside the published figures of later work"}
# box and mask mAP@0.5 over the 14 tasks as published (CoTDet's table), on COCO-Tasks with detections
PUBLISHED = (("GGNN (Sawatzky et al., CVPR 2019)", 0.326, 0.324), ("TOIST (NeurIPS 2022)", 0.441, 0.388),
             ("CoTDet (ICCV 2023), paper", 0.569, 0.536), ("CoTDet (ICCV 2023), released weights", 0.598, 0.560))


@dataclass
class BenchmarkTables:
    """Summary per (row, setting), the two paper tables and the per-task tables (setting -> frame)."""

    summary: pd.DataFrame
    table2: pd.DataFrame
    table3: pd.DataFrame
    per_task: dict[str, pd.DataFrame]
    masks: pd.DataFrame

    @property
    def markdown(self) -> str:
        """Everything as one Markdown document."""
        parts = []
        for key in ("table2", "table3"):
            frame = getattr(self, key)
            if len(frame):
                parts.append(f"## {TABLE_TITLES[key]}\n\n{paper_table_markdown(frame)}")
        parts.append(f"## {TABLE_TITLES['masks']}\n\n{mask_table_markdown(self.masks)}")
        for setting, frame in self.per_task.items():
            parts.append(f"## Per-task AP@0.5, {setting_label(setting)} (mean over seeds)\n\n"
                         f"{per_task_markdown(frame)}")
        parts.append("Ours: mean ± sample standard deviation over seeds (n = seeds). "
                     "Paper: COCO-Tasks with Faster R-CNN detections; – = not run / not reported.")
        return "\n\n".join(parts) + "\n"


def run_frame(runs: list[dict]) -> pd.DataFrame:
    """One row per (row, setting, seed, task) with its AP@0.5 (NaN for tasks without preferred objects)."""
    records = [{"row": r["row"], "setting": r["setting"], "seed": r["seed"], "task": int(t),
                "ap50": np.nan if ap is None else ap} for r in runs for t, ap in r["ap50"].items()]
    return pd.DataFrame(records, columns=["row", "setting", "seed", "task", "ap50"])


def summarise(runs: list[dict]) -> pd.DataFrame:
    """mAP@0.5 per (row, setting): mean and sample std over seeds, number of seeds, the paper's figure."""
    records = []
    for (row, setting), group in pd.DataFrame(runs).groupby(["row", "setting"], sort=False):
        maps = group["map50"].astype(float).to_numpy()
        masks = np.array([np.nan if v is None else v for v in group.get("mask_map50", [None] * len(group))], float)
        (mean, std), (mask_mean, mask_std) = seed_spread(maps), seed_spread(masks)
        records.append({"row": row, "label": ROWS[row].label, "setting": setting, "mean": mean, "std": std,
                        "seeds": len(maps), "paper": paper_figure(row, setting), "mask_mean": mask_mean,
                        "mask_std": mask_std})
    return pd.DataFrame(records, columns=["row", "label", "setting", "mean", "std", "seeds", "paper",
                                          "mask_mean", "mask_std"])


def seed_spread(values: np.ndarray | list[float]) -> tuple[float, float]:
    """Mean and sample std (``ddof=1``, as the paper's mean ± std over seeds) of ``values`` over seeds;
    NaN where a seed has none (no masks, no mAP), and a NaN std for a single seed (no spread)."""
    values = np.asarray(values, dtype=float)
    if not len(values) or np.isnan(values).any():
        return np.nan, np.nan
    return float(values.mean()), float(values.std(ddof=1)) if len(values) > 1 else np.nan


def mask_table(summary: pd.DataFrame) -> pd.DataFrame:
    """Box and mask mAP@0.5: the published rows (``source`` published), then ours per row and setting."""
    published = [{"method": m, "setting": SETTING_LABELS[DETECTIONS], "source": "published", "box_mean": box,
                  "box_std": np.nan, "mask_mean": mask, "mask_std": np.nan} for m, box, mask in PUBLISHED]
    ours = [{"method": r.label, "setting": setting_label(r.setting), "source": "ours", "box_mean": r.mean,
             "box_std": r.std, "mask_mean": r.mask_mean, "mask_std": r.mask_std}
            for r in summary.itertuples(index=False)]
    return pd.DataFrame(published + ours, columns=["method", "setting", "source", "box_mean", "box_std",
                                                   "mask_mean", "mask_std"])


def mask_table_markdown(frame: pd.DataFrame) -> str:
    """The box and mask table as Markdown (– where a row has no masks)."""
    head = ["Method", "Boxes", "Source", "box mAP@0.5", "mask mAP@0.5"]
    body = [[r.method, r.setting, r.source, _ours(r.box_mean, r.box_std), _ours(r.mask_mean, r.mask_std)]
            for r in frame.itertuples(index=False)]
    return markdown_table(head, body)


def paper_table(summary: pd.DataFrame, rows: list[str]) -> pd.DataFrame:
    """One line per row: ours (mean, std) and the paper's figure for each setting run (ground-truth boxes and
    each detection set, at least the two paper columns)."""
    records = []
    for row in rows:
        record = {"row": row, "method": ROWS[row].label}
        for setting in _table_settings(summary):
            hit = summary[(summary["row"] == row) & (summary["setting"] == setting)]
            record[f"{setting}_mean"] = hit["mean"].iloc[0] if len(hit) else np.nan
            record[f"{setting}_std"] = hit["std"].iloc[0] if len(hit) else np.nan
            record[f"{setting}_paper"] = paper_figure(row, setting)
        record["seeds"] = int(summary.loc[summary["row"] == row, "seeds"].max())
        records.append(record)
    return pd.DataFrame(records)


def _table_settings(summary: pd.DataFrame) -> list[str]:
    """The columns of Tables 2 and 3: ground-truth boxes, then the detection sets run (``detections`` when none)."""
    ran = ordered_settings(summary["setting"])
    return ["gt", *([s for s in ran if s != "gt"] or [DETECTIONS])]


def _frame_settings(frame: pd.DataFrame) -> list[str]:
    """The settings of a Table 2/3 frame, from its ``{setting}_mean`` columns."""
    return [c.removesuffix("_mean") for c in frame.columns if c.endswith("_mean")]


def per_task_table(frame: pd.DataFrame, setting: str, rows: list[str], tasks: list[int]) -> pd.DataFrame:
    """AP@0.5 per row and task (mean over seeds), with the row's mAP as the last column."""
    part = frame[frame["setting"] == setting]
    wide = part.groupby(["row", "task"])["ap50"].mean().unstack("task").reindex(columns=tasks)
    wide = wide.reindex([r for r in rows if r in wide.index])
    per_seed = part.groupby(["row", "seed"])["ap50"].mean().groupby("row").mean()
    wide.columns = [str(t) for t in wide.columns]
    wide["mAP"] = per_seed.reindex(wide.index)
    wide.insert(0, "method", [ROWS[r].label for r in wide.index])
    return wide.reset_index()


def build_tables(runs: list[dict], rows: list[str], tasks: list[int]) -> BenchmarkTables:
    """All tables of the given runs; Table 2 and 3 keep the paper's row order and only the rows run."""
    summary = summarise(runs)
    ran = [r for r in rows if r in set(summary["row"])]
    frame = run_frame(runs)
    per_task = {s: per_task_table(frame, s, ran, tasks) for s in ordered_settings(frame["setting"])}
    return BenchmarkTables(summary, paper_table(summary, [r for r in TABLE2_ROWS if r in ran]),
                           paper_table(summary, [r for r in TABLE3_ROWS if r in ran]), per_task,
                           mask_table(summary))


def _number(value: float) -> str:
    return DASH if value != value else f"{value:.3f}"


def _ours(mean: float, std: float, pm: str = "±") -> str:
    if mean != mean:
        return DASH
    return f"{mean:.3f}" if std != std else f"{mean:.3f} {pm} {std:.3f}"


def _paper_cells(frame: pd.DataFrame, pm: str) -> tuple[list[str], list[list[str]]]:
    settings = _frame_settings(frame)
    head = ["Method"] + [f"{setting_label(s)} {who}" for s in settings for who in ("(ours)", "(paper)")]
    body = [[r["method"]] + [cell for s in settings for cell in
                             (_ours(r[f"{s}_mean"], r[f"{s}_std"], pm), _number(r[f"{s}_paper"]))]
            for r in frame.to_dict("records")]
    return head, body


def paper_table_markdown(frame: pd.DataFrame) -> str:
    """A Table 2/3 frame as Markdown, ours as mean ± std."""
    return markdown_table(*_paper_cells(frame, "±"))


def paper_table_latex(frame: pd.DataFrame) -> str:
    """A Table 2/3 frame as a booktabs ``tabular``."""
    return latex_table(*_paper_cells(frame, "±"))


def _per_task_cells(frame: pd.DataFrame) -> tuple[list[str], list[list[str]]]:
    columns = [c for c in frame.columns if c != "row"]
    head = ["Method"] + [f"task {c}" if c.isdigit() else c for c in columns[1:]]
    body = [[row[0]] + [_number(v) for v in row[1:]] for row in frame[columns].itertuples(index=False)]
    return head, body


def per_task_markdown(frame: pd.DataFrame) -> str:
    """A per-task AP frame as Markdown."""
    return markdown_table(*_per_task_cells(frame))


def bar_chart(tables: BenchmarkTables, path: Path) -> None:
    """Horizontal bars per row and setting: ours (with std over seeds) beside the paper's figure."""
    settings = ordered_settings(tables.summary["setting"])
    rows = list(dict.fromkeys(tables.summary["row"]))
    fig = Figure(figsize=(5.5 * len(settings), 0.45 * len(rows) + 1.5))
    axes = fig.subplots(1, len(settings), sharey=True, squeeze=False)
    y = np.arange(len(rows))
    for ax, setting in zip(axes[0], settings, strict=True):
        part = tables.summary[tables.summary["setting"] == setting].set_index("row").reindex(rows)
        ax.barh(y - 0.2, part["mean"], 0.4, xerr=part["std"].fillna(0), label="ours", color="tab:blue")
        ax.barh(y + 0.2, part["paper"], 0.4, label="paper", color="tab:gray", alpha=0.6)
        ax.set_title(setting_label(setting))
        ax.set_xlabel("mAP@0.5")
        ax.set_xlim(0, 1)
        ax.grid(axis="x", alpha=0.3)
    axes[0][0].set_yticks(y, [ROWS[r].label for r in rows])
    axes[0][0].invert_yaxis()
    axes[0][-1].legend(loc="lower right")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)


def write_tables(tables: BenchmarkTables, out: str | Path, settings: list[str] = (),
                 notes: list[str] = ()) -> list[Path]:
    """Write Tables 2 and 3 and the per-task tables (.md, .csv, .tex), the chart and ``report.md`` (with
    ``settings``, Markdown list lines of how the run was made, and the run's ``notes`` under the tables)."""
    out = Path(out)
    written: dict[Path, str] = {}
    for key in ("table2", "table3"):
        frame = getattr(tables, key)
        if len(frame):
            written[out / f"{key}.md"] = f"# {TABLE_TITLES[key]}\n\n{paper_table_markdown(frame)}"
            written[out / f"{key}.csv"] = frame.to_csv(index=False, float_format="%.4f", lineterminator="\n")
            written[out / f"{key}.tex"] = paper_table_latex(frame)
    written[out / "masks.md"] = f"# {TABLE_TITLES['masks']}\n\n{mask_table_markdown(tables.masks)}"
    written[out / "masks.csv"] = tables.masks.to_csv(index=False, float_format="%.4f", lineterminator="\n")
    for setting, frame in tables.per_task.items():
        stem = out / f"per_task_{setting}"
        written[stem.with_suffix(".md")] = per_task_markdown(frame)
        written[stem.with_suffix(".csv")] = frame.to_csv(index=False, float_format="%.4f", lineterminator="\n")
        written[stem.with_suffix(".tex")] = latex_table(*_per_task_cells(frame))
    made = "\n## Settings of this run (provenance.json)\n\n" + "\n".join(settings) + "\n" if settings else ""
    made += "\n## Notes\n\n" + "".join(f"- {note}\n" for note in notes) if notes else ""
    written[out / "report.md"] = ("# Benchmark\n\n![ours against the paper](benchmark.png)\n\n" + tables.markdown
                                  + made)
    for path, text in written.items():
        write_text_atomic(path, text)
    bar_chart(tables, out / "benchmark.png")
    return [*written, out / "benchmark.png"]
