"""Compute every statistic and figure of a dataset folder, then write them all (only once all succeeded)."""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import orjson
import pandas as pd
from tqdm import tqdm

from cocotasks.class_priors import class_priors
from cocotasks.io.atomic import write_bytes_atomic
from cocotasks.io.errors import input_error
from cocotasks.vote_table import VoteTable

from .agreement import agreement_by_task, annotator_agreement, dawid_skene_flips, object_frame
from .figures import (
    agreement_figure,
    annotator_figure,
    chosen_by_class_figure,
    preferred_per_image_figure,
    render,
)
from .inputs import Dataset, load_dataset, load_votes
from .table1 import table1, task_names
from .table_formats import to_csv, to_latex, to_markdown

DEFAULT_CLASS_TASKS = (4, 10)
DEFAULT_HISTOGRAM_TASKS = (2, 8)
FIGURE_NAMES = ("chosen_by_class", "preferred_per_image", "agreement_per_task", "annotator_agreement")
TABLE_NAMES = ("table1.csv", "table1.md", "table1.tex", "class_priors.csv", "agreement.csv",
               "annotator_agreement.csv", "dawid_skene.csv", "dawid_skene_flips.csv", "summary.json")
OUTPUT_NAMES = TABLE_NAMES + tuple(f"{n}.{ext}" for n in FIGURE_NAMES for ext in ("png", "pdf"))


@dataclass
class Stats:
    """Everything ``cocotasks stats`` computes; ``files`` maps output file names to their bytes."""

    dataset: Dataset
    table1: pd.DataFrame
    agreement: pd.DataFrame | None = None
    annotators: pd.DataFrame | None = None
    dawid_skene: pd.DataFrame | None = None
    flips: pd.DataFrame | None = None
    priors: pd.DataFrame | None = None
    notes: list[str] = field(default_factory=list)
    files: dict[str, bytes] = field(default_factory=dict)


def compute_stats(annotations: str | Path, votes: Sequence[str | Path] = (), splits: Sequence[str] | None = None,
                  class_tasks: Sequence[int] | None = None, histogram_tasks: Sequence[int] | None = None,
                  prior_split: str | None = None, other_share: float = 0.03, dawid_skene: bool = True,
                  progress: bool = True, tasks: Sequence[int] | None = None) -> Stats:
    """Read a dataset folder (released or positives-only) and optional raw votes; compute all outputs.

    ``class_tasks`` / ``histogram_tasks`` pick the tasks of the two dataset figures (defaults: the
    paper's 4, 10 and 2, 8, or the first two tasks present); ``prior_split`` the split of the
    class-prior table (default train when read, else every split read); ``tasks`` narrows the
    dataset and the votes to those tasks.
    """
    with tqdm(total=7, desc="stats", unit="step", disable=not progress, leave=False) as bar:
        bar.set_postfix_str("read annotations")
        dataset = load_dataset(annotations, splits, tasks)
        class_tasks = _figure_tasks(dataset, class_tasks, DEFAULT_CLASS_TASKS, "class_tasks")
        histogram_tasks = _figure_tasks(dataset, histogram_tasks, DEFAULT_HISTOGRAM_TASKS, "histogram_tasks")
        if prior_split is not None and prior_split not in dataset.splits:
            raise input_error(annotations, None, f"prior split {prior_split!r} was not read (splits: {dataset.splits})")
        _advance(bar, "read votes")
        # the votes grouped once, in the table's items
        table = load_votes(votes, dataset, only_its_tasks=tasks is not None) if votes else None
        stats = Stats(dataset, pd.DataFrame())
        _advance(bar, "agreement")
        if table is not None:
            stats.agreement = agreement_by_task(table)
        stats.table1 = table1(dataset, stats.agreement)
        _advance(bar, "annotators")
        if table is not None:
            stats.annotators = annotator_agreement(table)
        _advance(bar, "Dawid–Skene")
        if table is not None and dawid_skene:
            stats.dawid_skene, stats.flips = dawid_skene_flips(table, progress=progress)
        _advance(bar, "class priors")
        stats.notes = _notes(dataset, table)
        if dataset.complete:
            wanted = prior_split or "train"
            splits_used = [wanted] if wanted in dataset.splits else dataset.splits
            stats.priors = class_priors(dataset.objects[dataset.objects["split"].isin(splits_used)])
            stats.notes.append(f"class priors computed on split(s) {splits_used}")
        _advance(bar, "figures")
        _figures_to_files(stats, class_tasks, histogram_tasks, other_share)
        _tables_to_files(stats, table)
        bar.update()
    return stats


def _advance(bar: tqdm, label: str) -> None:
    bar.update()
    bar.set_postfix_str(label)


def _figure_tasks(dataset: Dataset, chosen: Sequence[int] | None, default: Sequence[int], option: str) -> list[int]:
    if chosen:
        unknown = [t for t in chosen if t not in dataset.tasks]
        if unknown:
            raise input_error(dataset.directory, None, f"{option}: tasks {unknown} are not in the annotations "
                              f"(tasks: {dataset.tasks})")
        return list(chosen)
    present = [t for t in default if t in dataset.tasks]
    return present or dataset.tasks[:2]


def _figures_to_files(stats: Stats, class_tasks: list[int], histogram_tasks: list[int], other_share: float) -> None:
    dataset = stats.dataset
    names = task_names(dataset.tasks)
    figures = {
        "chosen_by_class": chosen_by_class_figure(dataset.objects, class_tasks, names, other_share),
        "preferred_per_image": preferred_per_image_figure(dataset.objects, dataset.images, histogram_tasks, names),
    }
    if stats.agreement is not None:
        figures["agreement_per_task"] = agreement_figure(stats.table1)
        figures["annotator_agreement"] = annotator_figure(stats.annotators)
    for name, fig in figures.items():
        for ext, data in render(fig).items():
            stats.files[f"{name}.{ext}"] = data


def _notes(dataset: Dataset, votes: VoteTable | None) -> list[str]:
    notes = [f"input: {dataset.format} format, splits {dataset.splits}, {len(dataset.tasks)} tasks, "
             f"{len(dataset.images)} task-images, {len(dataset.objects)} task-objects"]
    if not dataset.complete:
        notes.append("objects_of_selected_categories, intra_class_differentiations, class priors: not computable "
                     "(positives-only input lists preferred objects only)")
    if votes is None:
        notes.append("annotation_consistency, fleiss_kappa, krippendorff_alpha: not computable (no votes given)")
        return notes
    counts = object_frame(votes)
    notes.append(f"votes: {votes.n_votes} from {votes.n_workers} annotators on {votes.n_items} of the "
                 f"{len(dataset.objects)} task-objects")
    unvoted = sorted(set(dataset.tasks) - set(votes.keys[:, 0].tolist()))
    if unvoted:
        notes.append(f"agreement not computable for tasks {unvoted} (no votes)")
    labelled = counts.merge(dataset.objects[["task", "image_id", "ann_id", "preferred"]],
                            on=["task", "image_id", "ann_id"])
    mismatched = int((labelled["majority"] != labelled["preferred"]).sum())
    if mismatched:
        notes.append(f"{mismatched} voted objects carry a label that differs from their majority vote (2k > n)")
    return notes


def _tables_to_files(stats: Stats, votes: VoteTable | None) -> None:
    files = stats.files
    files["table1.csv"] = to_csv(stats.table1).encode()
    files["table1.md"] = to_markdown(stats.table1, stats.notes).encode()
    files["table1.tex"] = to_latex(stats.table1).encode()
    if stats.priors is not None:
        files["class_priors.csv"] = to_csv(stats.priors).encode()
    if stats.agreement is not None:
        files["agreement.csv"] = to_csv(stats.agreement.reset_index()).encode()
        files["annotator_agreement.csv"] = to_csv(stats.annotators).encode()
    if stats.dawid_skene is not None:
        files["dawid_skene.csv"] = to_csv(stats.dawid_skene).encode()
        files["dawid_skene_flips.csv"] = to_csv(stats.flips).encode()
    dataset = stats.dataset
    summary = {
        "annotations": str(dataset.directory), "format": dataset.format, "splits": dataset.splits,
        "tasks": dataset.tasks,
        "images_per_task": {str(t): int(n) for t, n in dataset.images.groupby("task").size().items()},
        "task_objects": len(dataset.objects), "votes": 0 if votes is None else votes.n_votes,
        "voted_objects": 0 if votes is None else votes.n_items,
        "annotators": 0 if votes is None else votes.n_workers,
        "notes": stats.notes, "files": sorted(files),
    }
    files["summary.json"] = orjson.dumps(summary, option=orjson.OPT_INDENT_2)


def write_stats(stats: Stats, out: str | Path) -> list[Path]:
    """Write every output file atomically into ``out`` and drop stale outputs of an earlier run."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise input_error(out, None, "output path exists and is not a folder")
    written = []
    for name, data in stats.files.items():
        write_bytes_atomic(out / name, data)
        written.append(out / name)
    for name in OUTPUT_NAMES:
        if name not in stats.files:
            with contextlib.suppress(FileNotFoundError):
                (out / name).unlink()
    return written


def run_stats(annotations: str | Path, out: str | Path, votes: Sequence[str | Path] = (), **options) -> Stats:
    """Compute and write Table 1, agreement, class priors and figures (``cocotasks stats`` as a call).

    Example: ``run_stats("world/annotations", "world/stats", votes=["world/votes_train.json",
    "world/votes_test.json"])``. ``options`` are those of :func:`compute_stats`.
    """
    stats = compute_stats(annotations, votes, **options)
    write_stats(stats, out)
    return stats
