"""``cocotasks predict``: per-task COCO results of a checkpoint on ground-truth boxes or detections."""

from __future__ import annotations

from pathlib import Path

import click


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
def predict(checkpoint: str, annotations_dir: str, split: str, out_dir: str, features: str | None,
            detections: str | None, images_dir: str | None, threads: int | None, device: str) -> None:
    """Score every candidate for every task of the checkpoint; score = p (× detection score), or for the
    ranker its rank score 1 - (r - 1)/n among the image's detections scoring at least 0.1."""
    from cocotasks.model.threads import configure_threads

    configure_threads(threads)
    from cocotasks.errors import CocoTasksError
    from cocotasks.io.feature_file import FeatureCache, FeatureTag
    from cocotasks.model.checkpoints import load_checkpoint
    from cocotasks.model.estimator import GGNNEstimator
    from cocotasks.split import load_split
    from cocotasks.task_results import write_results

    state = load_checkpoint(checkpoint)
    finetuned = state.get("finetune") is not None
    cache = None
    if state.get("feature_tag") is not None:
        if features is None:
            raise CocoTasksError(f"{checkpoint}: the model reads cached features; give --features")
        cache = FeatureCache(features)
        cache.check_tag(FeatureTag(**state["feature_tag"]), f"checkpoint {checkpoint}")
    if finetuned and images_dir is None:
        raise CocoTasksError(f"{checkpoint}: the backbone was fine-tuned; give --images")
    data = load_split(annotations_dir, split, features=cache, tasks=state["tasks"], detections=detections,
                      images_dir=images_dir if finetuned else None)
    estimator = GGNNEstimator.from_state_dict(state, device=device)
    paths = write_results(estimator.predict_results(data), out_dir, split)
    where = "detections" if detections else "ground-truth boxes"
    click.echo(f"{Path(out_dir)}: {len(paths)} task file(s) on {data.n_objects} {where} of {data.n_images} images")
