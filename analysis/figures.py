"""Dataset figures: chosen objects by class, preferred objects per image, agreement per task."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from cocotasks.categories import category_by_id
from cocotasks.figure_files import figure_bytes

HISTOGRAM_CAP = 10  # counts at or above this share one bar labelled "≥10"
PIE_LABEL_SHARE = 0.06  # slices at least this wide carry their percentage


def _grid(count: int, width: float, height: float) -> tuple[Figure, list]:
    cols = min(count, 3)
    rows = math.ceil(count / cols)
    fig = Figure(figsize=(width * cols, height * rows), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel().tolist()
    for ax in axes[count:]:
        ax.set_visible(False)
    return fig, axes[:count]


def class_shares(chosen: pd.DataFrame, task: int, other_share: float) -> pd.Series:
    """Chosen objects of ``task`` per class name, classes under ``other_share`` pooled as ``other``."""
    names = category_by_id()
    counts = chosen.loc[chosen["task"] == task, "coco_category_id"].value_counts()
    counts.index = [names[c]["name"] if c in names else f"class {c}" for c in counts.index]
    small = counts / max(counts.sum(), 1) < other_share
    if small.sum() > 1:
        counts = pd.concat([counts[~small], pd.Series({"other": counts[small].sum()})])
    return counts


def chosen_by_class_figure(objects: pd.DataFrame, tasks: list[int], names: dict[int, str],
                           other_share: float = 0.03) -> Figure:
    """One pie per task: the share of each COCO class among the task's chosen objects."""
    chosen = objects[objects["preferred"] == 1]
    fig, axes = _grid(len(tasks), 6.5, 4.2)
    for ax, task in zip(axes, tasks, strict=True):
        shares = class_shares(chosen, task, other_share)
        ax.set_title(f"Task {task}: {names[task]}\n{int(shares.sum())} chosen objects", fontsize=11)
        if shares.empty:
            ax.text(0.5, 0.5, "no chosen objects", ha="center", va="center", transform=ax.transAxes)
            ax.set_axis_off()
            continue
        fractions = shares.to_numpy() / shares.sum()
        labels = [f"{name} ({share:.0%})" for name, share in zip(shares.index, fractions, strict=True)]
        colors = ["0.75" if name == "other" else f"C{i % 10}" for i, name in enumerate(shares.index)]
        # percentages only on slices wide enough to hold them; every class named in the legend beside
        wedges, _, _ = ax.pie(shares.to_numpy(), colors=colors, startangle=90, counterclock=False,
                              autopct=lambda pct: f"{pct:.0f}%" if pct >= PIE_LABEL_SHARE * 100 else "",
                              pctdistance=0.72, textprops={"fontsize": 8},
                              wedgeprops={"edgecolor": "white", "linewidth": 1})
        ax.legend(wedges, labels, loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8, frameon=False)
        ax.set_aspect("equal")
    return fig


def preferred_per_image_figure(objects: pd.DataFrame, images: pd.DataFrame, tasks: list[int],
                               names: dict[int, str]) -> Figure:
    """One histogram per task: how many of its images have 0, 1, 2, … preferred objects."""
    chosen = objects[objects["preferred"] == 1]
    fig, axes = _grid(len(tasks), 5.0, 3.6)
    bins = np.arange(HISTOGRAM_CAP + 1)
    for ax, task in zip(axes, tasks, strict=True):
        per_image = chosen[chosen["task"] == task].groupby("image_id").size()
        task_images = images.loc[images["task"] == task, "image_id"].drop_duplicates()
        counts = per_image.reindex(task_images, fill_value=0).clip(upper=HISTOGRAM_CAP)
        heights = np.bincount(counts.to_numpy(dtype=np.int64), minlength=HISTOGRAM_CAP + 1)
        ax.bar(bins, heights, color="tab:blue", width=0.8)
        ax.set_xticks(bins, [str(b) for b in bins[:-1]] + [f"≥{HISTOGRAM_CAP}"])
        ax.set_xlabel("preferred objects in the image")
        ax.set_ylabel("images")
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))  # counts of images: whole numbers only
        ax.set_title(f"Task {task}: {names[task]} ({len(task_images)} images)", fontsize=11)
        ax.grid(axis="y", alpha=0.3)
    return fig


def agreement_figure(table: pd.DataFrame) -> Figure:
    """Grouped bars per task (and overall): consistency, Fleiss' kappa, Krippendorff's alpha."""
    measures = [("annotation_consistency", "annotation consistency"), ("fleiss_kappa", "Fleiss' κ"),
                ("krippendorff_alpha", "Krippendorff's α")]
    labels = [f"{t}: {n}" if t != "overall" else "overall" for t, n in zip(table["task"], table["name"], strict=True)]
    fig = Figure(figsize=(8.0, 0.45 * len(labels) + 1.5), layout="constrained")
    ax = fig.subplots()
    y = np.arange(len(labels))
    height = 0.8 / len(measures)
    lowest = 0.0
    for i, (column, label) in enumerate(measures):
        values = pd.to_numeric(table[column], errors="coerce").astype("float64").to_numpy(na_value=np.nan)
        known = np.isfinite(values)
        lowest = min(lowest, float(values[known].min()) if known.any() else 0.0)
        ax.barh(y[known] + (i - 1) * height, values[known], height=height, label=label, color=f"C{i}")
        for row in y[~known]:
            ax.text(0.01, row + (i - 1) * height, f"{label}: not computable", va="center", fontsize=7,
                    color=f"C{i}")
    ax.set_yticks(y, labels, fontsize=9)
    ax.invert_yaxis()
    ax.set_xlim(lowest - 0.02 if lowest < 0 else 0.0, 1.0)
    ax.set_xlabel("agreement")
    ax.axvline(0, color="black", linewidth=0.8)
    fig.legend(loc="outside lower center", ncols=len(measures), fontsize=9)
    ax.grid(axis="x", alpha=0.3)
    ax.set_title("Annotator agreement per task")
    return fig


def annotator_figure(annotators: pd.DataFrame, flagged: int = 5) -> Figure:
    """Each annotator's agreement with the majority of the others against their number of votes.

    The ``flagged`` least-agreeing annotators are named: the first candidates for a closer look.
    """
    fig = Figure(figsize=(7.0, 4.5), layout="constrained")
    ax = fig.subplots()
    points = ax.scatter(annotators["votes"], annotators["agreement"], c=annotators["kappa"].astype("float64"),
                        cmap="viridis", s=30, edgecolors="black", linewidths=0.3)
    fig.colorbar(points, ax=ax, label="Cohen's κ with the majority")
    for row in annotators.head(flagged).itertuples(index=False):
        ax.annotate(str(row.annotator), (row.votes, row.agreement), textcoords="offset points", xytext=(5, -3),
                    fontsize=8)
    if annotators["votes"].max() > 10 * max(annotators["votes"].min(), 1):
        ax.set_xscale("log")
    ax.set_xlabel("votes compared with the others' majority")
    ax.set_ylabel("agreement with the others' majority")
    named = min(flagged, len(annotators))
    ax.set_title(f"{len(annotators)} annotators; the {named} least agreeing named")
    ax.grid(alpha=0.3)
    return fig


def render(fig: Figure) -> dict[str, bytes]:
    """The figure as PNG (150 dpi) and PDF bytes."""
    return {fmt: figure_bytes(fig, fmt) for fmt in ("png", "pdf")}
