"""``cocotasks stats``: Table 1, annotator agreement, class priors and figures of a dataset folder."""

from __future__ import annotations

from pathlib import Path

import click

from cocotasks.cli_options import task_numbers_callback

from .report import compute_stats, write_stats
from .table_formats import to_markdown


def _splits(ctx: click.Context, param: click.Parameter, value: str | None) -> list[str] | None:
    if value is None:
        return None
    splits = [v.strip() for v in value.split(",") if v.strip()]
    bad = [s for s in splits if s not in ("train", "test")]
    if bad or not splits:
        raise click.BadParameter(f"expected train and/or test separated by commas, got {value!r}")
    return splits


@click.command("stats")
@click.option("--annotations", required=True, type=click.Path(path_type=Path),
              help="Folder of task_{t}_{split}.json files (released) or coco_task_{split}{t}.json (positives-only).")
@click.option("--votes", "votes", multiple=True, type=click.Path(path_type=Path),
              help="Raw-votes file {task: {image: {annotator: {ann: 0|1}}}}; repeat for several (train, test).")
@click.option("--splits", callback=_splits, help="Splits to read, e.g. train,test (default: every split present).")
@click.option("--out", required=True, type=click.Path(path_type=Path), help="Folder for the tables and figures.")
@click.option("--tasks", callback=task_numbers_callback,
              help="Only these tasks and their votes, e.g. 1-7 (default: every task present).")
@click.option("--class-tasks", callback=task_numbers_callback,
              help="Tasks of the chosen-objects-by-class figure (default 4,10).")
@click.option("--histogram-tasks", callback=task_numbers_callback,
              help="Tasks of the preferred-objects-per-image histogram (default 2,8).")
@click.option("--other-share", type=click.FloatRange(0, 1), default=0.03, show_default=True,
              help="Classes with a smaller share of a task's chosen objects are grouped as 'other'.")
@click.option("--prior-split", type=click.Choice(["train", "test"]),
              help="Split of the class-prior table (default train when read, else every split read).")
@click.option("--no-dawid-skene", is_flag=True, help="Skip the Dawid–Skene comparison with the majority vote.")
@click.option("--quiet", is_flag=True, help="No progress bar and no table on stdout.")
def stats(annotations: Path, votes: tuple[Path, ...], splits: list[str] | None, out: Path, tasks: list[int] | None,
          class_tasks: list[int] | None, histogram_tasks: list[int] | None, other_share: float,
          prior_split: str | None, no_dawid_skene: bool, quiet: bool) -> None:
    """Dataset statistics (the paper's Table 1), annotator agreement, class priors and figures.

    Writes table1.{csv,md,tex}, class_priors.csv, figures as PNG and PDF and, with votes,
    agreement.csv, annotator_agreement.csv and the Dawid–Skene comparison, all into OUT; nothing
    is written when the input is bad.
    """
    result = compute_stats(annotations, votes, splits=splits, class_tasks=class_tasks,
                           histogram_tasks=histogram_tasks, prior_split=prior_split, other_share=other_share,
                           dawid_skene=not no_dawid_skene, progress=not quiet, tasks=tasks)
    written = write_stats(result, out)
    if not quiet:
        click.echo(to_markdown(result.table1, result.notes))
        if result.dawid_skene is not None:
            overall = result.dawid_skene.iloc[-1]
            click.echo(f"Dawid–Skene vs majority: {overall['flips']} of {overall['objects']} objects flip")
    click.echo(f"wrote {len(written)} files to {out}")
