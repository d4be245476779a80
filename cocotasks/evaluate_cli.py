"""``cocotasks evaluate``: per-task AP@0.5 and the mean, as a table, CSV and JSON."""

from __future__ import annotations

from pathlib import Path

import click

from cocotasks.catalogue import load_catalogue
from cocotasks.cli_options import catalogue_option, parse_task_numbers, tasks_option
from cocotasks.evaluate import evaluate_predictions, evaluation_frame
from cocotasks.io.atomic import write_json_atomic, write_text_atomic
from cocotasks.provenance import provenance, read_provenance, write_provenance


def format_table(frame) -> str:
    """A plain-text table of an evaluation frame; tasks without AP show an empty cell."""
    lines = [f"{'task':>5}  {'name':<26} {'AP@0.5':>7} {'mask AP':>7} {'images':>7} {'preferred':>9}"]
    for r in frame.itertuples(index=False):
        ap, mask = (("" if v is None or v != v else f"{v:.3f}") for v in (r.ap50, r.mask_ap50))
        lines.append(f"{r.task!s:>5}  {r.name:<26} {ap:>7} {mask:>7} {r.images:>7} {r.preferred:>9}")
    return "\n".join(lines)


@click.command()
@click.option("--annotations", required=True, type=click.Path(file_okay=False), help="Folder of task_{t}_{split}.json.")
@click.option("--predictions", required=True, type=click.Path(file_okay=False),
              help="Folder of per-task COCO results task_{t}_{split}.json (category_id 1).")
@click.option("--split", default="test", show_default=True, type=click.Choice(["train", "test"]))
@click.option("--out", required=True, type=click.Path(file_okay=False), help="Folder for evaluation.csv/.json.")
@tasks_option
@catalogue_option
def evaluate(annotations: str, predictions: str, split: str, out: str, tasks: str | None,
             catalogue_path: str | None) -> None:
    """AP@0.5 per task (pycocotools COCOeval, preferred objects as ground truth) and the mean; mask AP@0.5
    too (iouType segm) when the predictions carry segmentation."""
    rows = evaluate_predictions(annotations, predictions, split, parse_task_numbers(tasks),
                                load_catalogue(catalogue_path))
    frame = evaluation_frame(rows)
    for r in rows:
        if r.note:
            click.echo(f"note: task {r.task}: {r.note}", err=True)
    click.echo(format_table(frame))
    out_dir = Path(out)
    write_text_atomic(out_dir / "evaluation.csv", frame.to_csv(index=False))
    doc = {"split": split, "annotations": str(annotations), "predictions": str(predictions),
           "tasks": [vars(r) for r in rows], "mean_ap50": frame["ap50"].iloc[-1],
           "mean_mask_ap50": frame["mask_ap50"].iloc[-1]}
    write_json_atomic(out_dir / "evaluation.json", doc, indent=True)
    record = provenance("evaluate", {"split": split, "tasks": [r.task for r in rows]},
                        {"annotations": annotations, "predictions": predictions})
    write_provenance(out_dir, {**record, "predictions_made_by": read_provenance(predictions)})
