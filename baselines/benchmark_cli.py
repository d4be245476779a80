"""``cocotasks benchmark``: train and evaluate the baselines and ablations, print Tables 2 and 3."""

from __future__ import annotations

import click
import torch

from cocotasks.baselines.benchmark import BenchmarkInputs, run_benchmark
from cocotasks.baselines.detector import PAPER_DETECTOR
from cocotasks.baselines.rows import EstimatorOptions, parse_rows, rows_help
from cocotasks.cli_options import parse_task_numbers, tasks_option
from cocotasks.io.errors import CocoTasksError
from cocotasks.model import FinetuneConfig
from cocotasks.weights import DEFAULT_WEIGHTS


def parse_seeds(text: str) -> list[int]:
    """``"0,1,2"`` -> [0, 1, 2]; anything else is a one-line error."""
    try:
        seeds = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise CocoTasksError(f"--seeds: expected integers separated by commas, got {text!r}") from None
    if not seeds:
        raise CocoTasksError("--seeds: give at least one seed")
    return list(dict.fromkeys(seeds))


@click.command(epilog=rows_help())
@click.option("--annotations", required=True, type=click.Path(file_okay=False),
              help="Folder of task_{t}_{train,test}.json.")
@click.option("--features", type=click.Path(dir_okay=False), default=None,
              help="Feature cache of every annotation (and detection) from `cocotasks features` "
                   "(needed unless --finetune).")
@click.option("--detections", type=click.Path(dir_okay=False), default=None,
              help="COCO detections of the test images; without it only the ground-truth-box column is run.")
@click.option("--images", type=click.Path(file_okay=False), default=None,
              help="Image folder (needed by the detector row, which trains on the pixels).")
@click.option("--rows", "rows_text", default=None, metavar="LIST",
              help="Comma-separated row names (default: every row the inputs allow; see the list below).")
@click.option("--seeds", "seeds_text", default="0,1,2", show_default=True, help="Seeds, e.g. 0,1,2.")
@tasks_option
@click.option("--out", required=True, type=click.Path(file_okay=False),
              help="Results folder; rerunning with the same folder resumes and skips finished results.")
@click.option("--device", default="cpu", show_default=True, help="torch device, e.g. cuda.")
@click.option("--images-per-step", type=click.IntRange(1), default=None,
              help="Images per optimiser step for every learned row (default: each preset's; the paper: 1). "
                   "Small datasets need small values to train enough steps.")
@click.option("--epochs", type=click.IntRange(1), default=None,
              help="Epochs of every learned row, each row's learning-rate schedule stretched by holding its first "
                   "rate longer (default: the paper's 3; a dataset of ~1,000 images needs about 20, as the demo uses).")
@click.option("--detector-iterations", default=150, show_default=True, type=click.IntRange(1),
              help="Training iterations of each task's detector.")
@click.option("--detector-size", default=320, show_default=True, type=click.IntRange(32),
              help="Shorter image side for the detector (the paper's Faster R-CNN: 800).")
@click.option("--detector-weights", default=DEFAULT_WEIGHTS, show_default=True,
              help="torchvision weights naming the detector's backbone, e.g. ResNet101_Weights.IMAGENET1K_V2.")
@click.option("--detector-paper", is_flag=True,
              help="The paper's detector settings in one switch: ResNet-101 (ResNet101_Weights.IMAGENET1K_V2), "
                   "800 px, learning rate 1e-4 (replaces --detector-weights and --detector-size; for a GPU).")
@click.option("--finetune", is_flag=True,
              help="Train every learned row end to end from the images, as the paper (backbone BatchNorm "
                   "statistics frozen, affine weights trained; needs --images; for a GPU, --device cuda).")
@click.option("--finetune-weights", default="ResNet101_Weights.IMAGENET1K_V2", show_default=True,
              help="Backbone trained with --finetune, by its torchvision weights (file from torch's hub cache).")
@click.option("--crop-size", default=224, show_default=True, type=click.IntRange(16),
              help="Crop side in pixels with --finetune (the paper: 224).")
@click.option("--threads", type=click.IntRange(1), default=None,
              help="torch CPU threads (default: torch's choice; 1 is fastest on a busy shared machine).")
@click.option("--save-models", "save_text", default=None, metavar="LIST",
              help="Learned rows whose fitted models to keep, as train-command checkpoints in "
                   "OUT/models/{row}/seed{seed}/ (for `cocotasks context` or `cocotasks predict`).")
@click.option("--progress/--no-progress", default=True, show_default=True, help="Show progress bars.")
def benchmark(annotations: str, features: str | None, detections: str | None, images: str | None,
              rows_text: str | None, seeds_text: str, tasks: str | None, out: str, device: str,
              images_per_step: int | None, epochs: int | None,
              detector_iterations: int, detector_size: int, detector_weights: str, detector_paper: bool,
              finetune: bool, finetune_weights: str, crop_size: int, threads: int | None, save_text: str | None,
              progress: bool) -> None:
    """Train and evaluate baselines and ablations over seeds; write Tables 2 and 3, per-task tables, chart.

    Every row is trained on the train split's ground-truth boxes and evaluated on the test split's
    ground-truth boxes and, with --detections, on the detections (final score = task score x
    detection score). The object detector row is trained once (first seed), as in the paper.
    """
    rows = parse_rows(rows_text) if rows_text else None
    if threads is not None:
        torch.set_num_threads(threads)
    seeds = parse_seeds(seeds_text)
    detector = {"iterations": detector_iterations, "min_size": detector_size,
                "max_size": max(detector_size * 5 // 3, detector_size), "backbone_weights": detector_weights}
    options = EstimatorOptions(
        device=device, progress=progress, detector={**detector, **(PAPER_DETECTOR if detector_paper else {})},
        training={key: value for key, value in (("images_per_step", images_per_step), ("epochs", epochs))
                  if value is not None},
        finetune=FinetuneConfig(weights=finetune_weights, crop_size=crop_size) if finetune else None)
    inputs = BenchmarkInputs(annotations, features, detections, images, tuple(parse_task_numbers(tasks) or ()))
    report = run_benchmark(inputs, out, rows, seeds, options, progress=progress,
                           save_models=parse_rows(save_text) if save_text else ())
    click.echo(report.markdown)
    for note in report.notes:
        click.echo(f"note: {note}", err=True)
    click.echo(f"{report.computed} results computed, {report.reused} reused; tables, chart and report.md in {out}",
               err=True)
