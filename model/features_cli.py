"""``cocotasks features``: cache backbone crop features for objects (and detections) and whole images."""

from __future__ import annotations

import datetime
import os

import click

from cocotasks.weights import DEFAULT_WEIGHTS, PAPER_WEIGHTS, RECIPE_2021_WEIGHTS

RENDEZVOUS_HOURS = 24  # ranks that finish early wait this long at the barrier for the others


@click.command("features")
@click.option("--annotations", "annotations_dir", required=True, type=click.Path(file_okay=False),
              help="Directory of task_{t}_{split}.json files (all their objects get a vector).")
@click.option("--images", "images_dir", required=True, type=click.Path(file_okay=False),
              help="Folder of the image files, or the folder above theirs (e.g. coco/ with train2014/, val2014/).")
@click.option("--weights", default=DEFAULT_WEIGHTS, show_default=True,
              help=f"Backbone, by its torchvision weights: {DEFAULT_WEIGHTS} (offline default), {PAPER_WEIGHTS} "
                   f"(the paper's ResNet-101, file resnet101-63fe2227.pth) or {RECIPE_2021_WEIGHTS} (ResNet-101 "
                   "trained with torchvision's 2021 recipe, not the paper's).")
@click.option("--out", required=True, type=click.Path(dir_okay=False), help="HDF5 feature file to write or finish.")
@click.option("--detections", type=click.Path(dir_okay=False), help="COCO results file: also cache its detections.")
@click.option("--device", default="cpu", show_default=True, help="cpu, cuda or cuda:N.")
@click.option("--crop-size", type=click.IntRange(16, 1024), default=224, show_default=True)
@click.option("--batch-size", type=click.IntRange(1), default=64, show_default=True, help="Crops per forward.")
@click.option("--workers", type=click.IntRange(0), default=2, show_default=True, help="Image-loading processes.")
@click.option("--threads", type=click.IntRange(1), help="Torch CPU threads (default: torch's choice).")
@click.option("--random-weights", is_flag=True, help="Random backbone initialisation (pipeline checks only).")
def features(annotations_dir: str, images_dir: str, weights: str, out: str, detections: str | None, device: str,
             crop_size: int, batch_size: int, workers: int, threads: int | None, random_weights: bool) -> None:
    """Compute a vector per COCO annotation id (and per detection) and per whole image; resumes an interrupted run.

    Under ``torchrun --nproc-per-node N`` each process computes every N-th image and rank 0 merges
    the parts into ``--out`` (``cuda`` then means ``cuda:LOCAL_RANK``, modulo the GPUs present).
    """
    from cocotasks.model.threads import configure_threads

    configure_threads(threads)
    settings = dict(device=device, detections=detections, crop_size=crop_size, batch_size=batch_size,
                    workers=workers, pretrained=not random_weights)
    if int(os.environ.get("WORLD_SIZE", "1")) > 1:
        computed = _run_sharded(annotations_dir, images_dir, weights, out, settings)
    else:
        from cocotasks.model.features import extract_features

        computed = extract_features(annotations_dir, images_dir, weights, out, **settings)
    click.echo(f"{out}: features of {computed} image(s) computed")


def _run_sharded(annotations_dir: str, images_dir: str, weights: str, out: str, settings: dict) -> int:
    """This process's part of a torchrun job (rendezvous from torchrun's environment, gloo barrier)."""
    import torch.distributed as dist

    from cocotasks.model.feature_shards import extract_features_sharded

    dist.init_process_group("gloo", timeout=datetime.timedelta(hours=RENDEZVOUS_HOURS))
    try:
        rank, world_size = dist.get_rank(), dist.get_world_size()
        if settings["device"] == "cuda":
            import torch

            local = int(os.environ.get("LOCAL_RANK", "0")) % max(torch.cuda.device_count(), 1)
            settings = {**settings, "device": f"cuda:{local}"}
        computed = extract_features_sharded(annotations_dir, images_dir, weights, out, rank, world_size,
                                            dist.barrier, **settings)
        if rank == 0:
            click.echo(f"{out}: merged the parts of {world_size} processes")
        return computed
    finally:
        dist.destroy_process_group()
