"""``cocotasks show``: PNG figures of images with the chosen objects, votes and scored predictions."""

from __future__ import annotations

from pathlib import Path

import click

from cocotasks.cli_options import task_numbers_callback
from cocotasks.io.errors import CocoTasksError

from .show import run_show


def _ids(ctx: click.Context, param: click.Parameter, value: str | None) -> list[int] | None:
    if not value:
        return None
    try:
        return list(dict.fromkeys(int(v) for v in value.split(",") if v.strip()))
    except ValueError:
        raise CocoTasksError(f"--ids: expected comma-separated image ids, got {value!r}") from None


@click.command("show")
@click.option("--annotations", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder of task_{t}_{split}.json files.")
@click.option("--images", "images_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder of the image files, or the folder above theirs (e.g. coco/ with train2014/, val2014/).")
@click.option("--task", "tasks", callback=task_numbers_callback, metavar="LIST",
              help="Task number(s), e.g. 1 or 1,5 (default: every task with images).")
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path), help="Folder for the PNGs.")
@click.option("--predictions", type=click.Path(file_okay=False, path_type=Path),
              help="Folder of task_{t}_{split}.json predictions (cocotasks predict).")
@click.option("--votes", type=click.Path(dir_okay=False, path_type=Path), help="Raw-votes file of the split.")
@click.option("--ids", callback=_ids, metavar="LIST", help="Image ids, e.g. 139,285: one figure each.")
@click.option("--limit", default=4, show_default=True, type=click.IntRange(1, 20),
              help="Images per gallery row (without --ids).")
@click.option("--split", default="test", show_default=True, type=click.Choice(["train", "test"]))
@click.option("--min-score", type=click.FloatRange(0, 1),
              help="Draw the predictions scored at least this as the model's choice (default: each image's top k, "
                   "k = the objects the majority chose there, at least 1).")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def show(annotations: Path, images_dir: Path, tasks: list[int] | None, out: Path, predictions: Path | None,
         votes: Path | None, ids: list[int] | None, limit: int, split: str, min_score: float | None,
         quiet: bool) -> None:
    """Figures like the paper's Fig. 3: the majority's choice in green, other objects faint.

    With --votes each object's yes/all count; with --predictions the model's top predictions with
    their scores, true positives, false positives and missed preferred objects drawn apart (IoU 0.5, as
    the evaluator matches). Without --ids one gallery per task: the images the model gets most
    right and most wrong, and where annotators split most.
    """
    written = run_show(annotations, images_dir, out, tasks, split, predictions, votes, ids, limit, min_score,
                       progress=not quiet)
    click.echo(f"{out}: {len(written)} figure(s)")
