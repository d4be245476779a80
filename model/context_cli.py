"""``cocotasks context``: the paper's scene-context analysis (neighbours by h⁰ against hᵀ) of a checkpoint."""

from __future__ import annotations

from pathlib import Path

import click


@click.command("context")
@click.option("--checkpoint", required=True, type=click.Path(dir_okay=False), help="checkpoint_epoch{N}.pt")
@click.option("--annotations", "annotations_dir", required=True, type=click.Path(file_okay=False),
              help="Directory of task_{t}_{split}.json files.")
@click.option("--features", type=click.Path(dir_okay=False), help="Feature file (same backbone as in training).")
@click.option("--split", default="test", show_default=True, type=click.Choice(["train", "test"]))
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder for context.csv and context.png / .pdf.")
@click.option("--neighbours", default=5, show_default=True, type=click.IntRange(1), help="Objects retrieved per query.")
@click.option("--threads", type=click.IntRange(1), help="Torch CPU threads (default: torch's choice).")
@click.option("--device", default="cpu", show_default=True)
@click.option("--quiet", is_flag=True, help="No progress bar.")
def context(checkpoint: str, annotations_dir: str, features: str | None, split: str, out_dir: Path, neighbours: int,
            threads: int | None, device: str, quiet: bool) -> None:
    """For each task and object, retrieve the nearest objects of other images by h⁰ and by hᵀ and
    predict the classes of their scenes from the query's; write the accuracies and a bar chart."""
    from cocotasks.model.threads import configure_threads

    configure_threads(threads)
    from cocotasks.model.checkpoints import load_fitted
    from cocotasks.model.context_analysis import scene_context, write_context

    data, estimator, *_ = load_fitted(checkpoint, annotations_dir, split, features, device=device)
    table = scene_context(estimator, data, neighbours, progress=not quiet)
    write_context(table, out_dir)
    for row in table.itertuples(index=False):
        if row.accuracy_h0 != row.accuracy_h0:
            click.echo(f"task {row.task:2d}: no accuracy: its objects lie in fewer than 2 images, or are no more "
                       f"than --neighbours {neighbours}, so no object has {neighbours} neighbours in other images")
            continue
        click.echo(f"task {row.task:2d}: accuracy by h0 {row.accuracy_h0:.4f}, by hT {row.accuracy_hT:.4f}")
    click.echo(f"{out_dir}: context.csv, context.png, context.pdf")
