"""The demo's quality-control section: the campaign's quality table and a trial with unreliable annotators."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from cocotasks.demo.quality_trial import (
    CLEAN,
    TrialRow,
    TrialSettings,
    majority_curve,
    run_trial,
    stopping_rows,
    trial_items,
)
from cocotasks.figure_files import write_figure
from cocotasks.text_tables import markdown_table
from cocotasks.worker_pool import forked_map

TRIAL = TrialSettings(careful=10, unreliable=4, agreement_target=0.65)  # 2 unreliable in 7, adaptive 5→9


def quality_markdown(table) -> str:
    """The quality table (``annotate quality``) as Markdown."""
    rows = [[r.annotator, str(r.jobs), *(("–" if np.isnan(v) else f"{v:.3f}") for v in
                                    (r.agreement, r.ds_sensitivity, r.ds_specificity, r.gold_accuracy)),
             "–" if np.isnan(r.seconds_per_job) else f"{r.seconds_per_job:.1f}", "yes" if r.flagged else "no"]
            for r in table.itertuples()]
    return markdown_table(["annotator", "jobs", "agreement", "DS sensitivity", "DS specificity", "gold accuracy",
                           "s/job", "flagged"], rows)


def trial_rows(world: Path, settings: TrialSettings = TRIAL) -> tuple[list[TrialRow], list[TrialRow]]:
    """The methods' rows (stop when confident after them) and the majority-of-n curve of a trial on ``world``.

    Two independent halves of about equal length run side by side in forked processes: stop when confident
    on the unreliable crowd, and the other methods with stop when confident on the clean crowd."""
    items = trial_items(world, settings)
    stopping, (methods, clean, curve) = forked_map(lambda half: half(), [
        lambda: stopping_rows(items, settings, crowds=(False,)),
        lambda: (run_trial(items, settings), stopping_rows(items, settings, crowds=(True,)),
                 majority_curve(items, settings, [3, 5, 7, 9]))])
    return methods + stopping + clean, curve


def accuracy_plot(rows: list[TrialRow], curve: list[TrialRow], path: Path) -> Path:
    """Accuracy against votes per item: the majority of n and each series of rows as a line (the clean crowd's
    dashed), every other method as a point; the right panel zooms on the rows within 1.5 points of the best."""
    fig = Figure(figsize=(11, 5), layout="tight")
    axes = fig.subplots(1, 2)
    series = list(dict.fromkeys(r.series.removesuffix(CLEAN) for r in rows if r.series))
    for ax in axes:
        ax.plot([r.votes_per_item for r in curve], [r.accuracy for r in curve], "o-", color="0.6",
                label="majority of n")
        for name in dict.fromkeys(r.series for r in rows if r.series):
            line = sorted((r for r in rows if r.series == name), key=lambda r: r.votes_per_item)
            clean = name.endswith(CLEAN)
            ax.plot([r.votes_per_item for r in line], [r.accuracy for r in line], "^" if clean else "v",
                    linestyle="--" if clean else "-", color=f"C{series.index(name.removesuffix(CLEAN))}", label=name)
        for n, row in enumerate(r for r in rows if not r.series):
            ax.plot(row.votes_per_item, row.accuracy, "s", color=f"C{n + len(series)}", label=row.method)
        ax.set_xlabel("votes per item (gold and discarded votes included)")
        ax.grid(alpha=0.3)
    best = max((r.accuracy for r in rows), default=1.0)
    near = [r for r in rows if r.accuracy >= best - 0.015]
    if near:
        axes[1].set_ylim(best - 0.015, best + 0.002)
        axes[1].set_xlim(min(r.votes_per_item for r in near) - 0.2, max(r.votes_per_item for r in near) + 0.2)
    axes[0].set_ylabel("accuracy against the hidden truth")
    axes[1].set_title("zoom", fontsize=9)
    axes[0].legend(fontsize=6.5, loc="lower right")
    return write_figure(fig, path.with_suffix(""), (path.suffix[1:],), dpi=120)[0]
