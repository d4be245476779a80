"""``cocotasks predict``: per-task COCO results of a checkpoint on ground-truth boxes or detections."""

from __future__ import annotations

from pathlib import Path

import click

from cocotasks.cli_options import task_numbers_callback


@click.command("predict")
@click.option("--checkpoint", required=True, type=click.Path(dir_okay=False), help="checkpoint_epoch{N}.pt")
@click.option("--annotations", "annotations_dir", required=True, type=click.Path(file_okay=False),
              help="Directory of task_{t}_{split}.json files (which images belong to which task).")
@click.option("--split", default="test", show_default=True, type=click.Choice(["train", "test"]))
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Directory for task_{t}_{split}.json results.")
@click.option("--features", type=click.Path(dir_okay=False), help="Feature file (same backbone as in training).")
@click.option("--detections", type=click.Path(dir_okay=False),
              help="COCO detections: predict on them (score > 0.02, top 128 per image) instead of gt boxes.")
@click.option("--images", "images_dir", type=click.Path(file_okay=False), help="Images, for fine-tuned checkpoints.")
@click.option("--threads", type=click.IntRange(1), help="Torch CPU threads (default: torch's choice).")
@click.option("--device", default="cpu", show_default=True)
@click.option("--tasks", callback=task_numbers_callback, metavar="LIST",
              help="Only these of the checkpoint's tasks, e.g. 1-7 (default: all it was trained on).")
def predict(checkpoint: str, annotations_dir: str, split: str, out_dir: str, features: str | None,
            detections: str | None, images_dir: str | None, threads: int | None, device: str,
            tasks: list[int] | None) -> None:
    """Score every candidate for every task of the checkpoint; score = p (× detection score), or for the
    ranker its rank score 1 - (r - 1)/n among the image's detections scoring at least 0.1. Candidates
    scored 0 are left out, as in the benchmark's files. Each result carries its candidate's mask (the
    object's, as RLE; a detection's own segmentation, if it has one)."""
    from cocotasks.model.threads import configure_threads

    configure_threads(threads)
    from cocotasks.model.checkpoints import load_fitted
    from cocotasks.provenance import provenance, write_provenance
    from cocotasks.task_results import write_results

    data, estimator = load_fitted(checkpoint, annotations_dir, split, features, detections, images_dir, device, tasks)
    paths = write_results(estimator.predict_results(data), out_dir, split)
    settings = {"split": split, "tasks": list(data.tasks), "candidates": "detections" if detections else "gt"}
    write_provenance(out_dir, provenance("predict", settings, {
        "checkpoint": checkpoint, "annotations": annotations_dir, "features": features, "detections": detections}))
    where = "detections" if detections else "ground-truth boxes"
    click.echo(f"{Path(out_dir)}: {len(paths)} task file(s) on {data.n_objects} {where} of {data.n_images} images")
