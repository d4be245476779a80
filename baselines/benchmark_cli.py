"""``cocotasks benchmark``: train and evaluate the baselines and ablations, print Tables 2 and 3."""

from __future__ import annotations

import click
import torch

from cocotasks.baselines.benchmark import BenchmarkInputs, run_benchmark
from cocotasks.baselines.detection_sets import parse_detection_sets, parse_named_files
from cocotasks.baselines.detector import PAPER_DETECTOR
from cocotasks.baselines.rows import EstimatorOptions, parse_rows, rows_help
from cocotasks.cli_options import parse_task_numbers, tasks_option
from cocotasks.io.errors import CocoTasksError
from cocotasks.model import DEFAULT_PROTOCOL, PROTOCOLS, FinetuneConfig
from cocotasks.weights import DEFAULT_WEIGHTS, PAPER_WEIGHTS, RECIPE_2021_WEIGHTS

DETECTOR_ITERATIONS = 150  # a CPU-sized run; --detector-paper's are PAPER_DETECTOR's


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
@click.option("--detections", "detections_text", multiple=True, metavar="[NAME=]FILE",
              help="COCO detections of the test images; without it only the ground-truth-box column is run. "
                   "Repeat as NAME=FILE for several sets, one column each (faster and yolo: the paper's Faster "
                   "R-CNN and YOLOv2 columns).")
@click.option("--detection-features", "detection_features_text", multiple=True, metavar="NAME=FILE",
              help="Feature file holding the detections of set NAME (default: --features).")
@click.option("--images", type=click.Path(file_okay=False), default=None,
              help="Image folder (needed by the detector row, which trains on the pixels).")
@click.option("--rows", "rows_text", default=None, metavar="LIST",
              help="Comma-separated row names (default: every row the inputs allow; see the list below).")
@click.option("--seeds", "seeds_text", default="0,1,2", show_default=True, help="Seeds, e.g. 0,1,2.")
@tasks_option
@click.option("--out", required=True, type=click.Path(file_okay=False),
              help="Results folder; rerunning with the same folder resumes and skips finished results.")
@click.option("--device", default="cpu", show_default=True, help="torch device, e.g. cuda.")
@click.option("--protocol", type=click.Choice(PROTOCOLS), default=DEFAULT_PROTOCOL, show_default=True,
              help="The learned rows as the paper's text describes them (paper) or as the authors' released code "
                   "trains and scores them where it differs (authors: ranker scored over every detection with "
                   "the test set's n and its learning rate stepped 1e-4/1e-5/1e-6, two-logit classifier, "
                   "swapped box normalisation, per-image clip, 64-object cap with replacement). "
                   "See docs/protocols.md.")
@click.option("--images-per-step", type=click.IntRange(1), default=None,
              help="Images per optimiser step for every learned row (default: 1, the paper's and the authors'; "
                   "more is faster, losses summed).")
@click.option("--epochs", type=click.IntRange(1), default=None,
              help="Epochs of every learned row, each row's learning-rate schedule stretched by holding its first "
                   "rate longer (default: the paper's 3; a dataset of ~1,000 images needs about 20, as the demo uses).")
@click.option("--detector-iterations", default=None, type=click.IntRange(1),
              help=f"Training iterations of each task's detector (default: {DETECTOR_ITERATIONS}; with "
                   f"--detector-paper {PAPER_DETECTOR['iterations']:,} of {PAPER_DETECTOR['batch_size']} images).")
@click.option("--detector-size", default=320, show_default=True, type=click.IntRange(32),
              help="Shorter image side for the detector (the paper's Faster R-CNN: 800).")
@click.option("--detector-weights", default=DEFAULT_WEIGHTS, show_default=True,
              help=f"torchvision weights naming the detector's backbone, e.g. {PAPER_WEIGHTS} (the paper's).")
@click.option("--detector-paper", is_flag=True,
              help="The paper's detector in one switch: ResNet-101 with the paper's ImageNet weights "
                   f"({PAPER_WEIGHTS}), learning rate 1e-4, 800 px (Faster R-CNN's standard scale); the paper "
                   f"does not state its iterations or batch size: {PAPER_DETECTOR['iterations']:,} of "
                   f"{PAPER_DETECTOR['batch_size']} images, ours (replaces --detector-weights and --detector-size; "
                   "for a GPU).")
@click.option("--finetune", is_flag=True,
              help="Train every learned row end to end from the images, as the paper (backbone BatchNorm "
                   "statistics frozen, affine weights trained; needs --images; for a GPU, --device cuda).")
@click.option("--finetune-weights", default=PAPER_WEIGHTS, show_default=True,
              help="Backbone trained with --finetune, by its torchvision weights (file from torch's hub cache): "
                   f"the paper's ResNet-101 by default, {RECIPE_2021_WEIGHTS} for torchvision's 2021 recipe.")
@click.option("--crop-size", default=224, show_default=True, type=click.IntRange(16),
              help="Crop side in pixels with --finetune (the paper: 224).")
@click.option("--threads", type=click.IntRange(1), default=None,
              help="torch CPU threads (default: torch's choice; 1 is fastest on a busy shared machine).")
@click.option("--save-models", "save_text", default=None, metavar="LIST",
              help="Learned rows whose fitted models to keep, as train-command checkpoints in "
                   "OUT/models/{row}/seed{seed}/ (for `cocotasks context` or `cocotasks predict`).")
@click.option("--progress/--no-progress", default=True, show_default=True, help="Show progress bars.")
def benchmark(annotations: str, features: str | None, detections_text: tuple[str, ...],
              detection_features_text: tuple[str, ...], images: str | None,
              rows_text: str | None, seeds_text: str, tasks: str | None, out: str, device: str, protocol: str,
              images_per_step: int | None, epochs: int | None,
              detector_iterations: int | None, detector_size: int, detector_weights: str, detector_paper: bool,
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
    detector = {"iterations": DETECTOR_ITERATIONS, "min_size": detector_size,
                "max_size": max(detector_size * 5 // 3, detector_size), "backbone_weights": detector_weights,
                **(PAPER_DETECTOR if detector_paper else {})}
    if detector_iterations is not None:
        detector["iterations"] = detector_iterations
    options = EstimatorOptions(
        device=device, progress=progress, detector=detector, protocol=protocol,
        training={key: value for key, value in (("images_per_step", images_per_step), ("epochs", epochs))
                  if value is not None},
        finetune=FinetuneConfig(weights=finetune_weights, crop_size=crop_size) if finetune else None)
    inputs = BenchmarkInputs(annotations, features, parse_detection_sets(detections_text), images,
                             tuple(parse_task_numbers(tasks) or ()),
                             dict(parse_named_files(text, "--detection-features") for text in detection_features_text))
    report = run_benchmark(inputs, out, rows, seeds, options, progress=progress,
                           save_models=parse_rows(save_text) if save_text else ())
    click.echo(report.markdown)
    for note in report.notes:
        click.echo(f"note: {note}", err=True)
    click.echo(f"{report.computed} results computed, {report.reused} reused; tables, chart and report.md in {out}",
               err=True)
