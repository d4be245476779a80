"""``cocotasks convert`` and ``cocotasks validate``: format conversion and file checks."""

from __future__ import annotations

from pathlib import Path

import click

from cocotasks.cli_options import parse_task_numbers, tasks_option
from cocotasks.convert import convert_positives_only
from cocotasks.io.detections import check_detection_images, read_detections
from cocotasks.io.errors import input_error
from cocotasks.io.feature_file import FeatureCache
from cocotasks.io.image_lists import image_list_path, read_image_list, write_image_list
from cocotasks.io.instances import decode_instances, load_instances
from cocotasks.io.jsonio import read_json_bytes
from cocotasks.io.positives_only import (
    POSITIVES_CATEGORY_NAMES,
    check_positives_only,
    find_positives_only_files,
    positives_only_data,
    positives_only_path,
    read_positives_only,
    write_positives_only,
)
from cocotasks.io.task_files import (
    find_task_files,
    read_task_columns,
    read_task_file,
    task_file_path,
    write_task_file,
)
from cocotasks.io.votes import read_votes


@click.command()
@click.option("--to", "target", default="released", show_default=True,
              type=click.Choice(["released", "positives-only"]),
              help="released: from positives-only files and COCO instances; positives-only: from released task files.")
@click.option("--positives", type=click.Path(exists=True, file_okay=False),
              help="Folder of positives-only files coco_task_{split}{t}.json (--to released).")
@click.option("--instances", type=click.Path(dir_okay=False),
              help="COCO instances file holding the images' objects, any COCO year (--to released).")
@click.option("--annotations", type=click.Path(exists=True, file_okay=False),
              help="Folder of released task files task_{t}_{split}.json (--to positives-only).")
@click.option("--out", required=True, type=click.Path(file_okay=False),
              help="Output folder: task_{t}_{split}.json and image_lists/, or coco_task_{split}{t}.json.")
@click.option("--split", default=None, type=click.Choice(["train", "test"]), help="Only this split.")
@tasks_option
def convert(target: str, positives: str | None, instances: str | None, annotations: str | None, out: str,
            split: str | None, tasks: str | None) -> None:
    """Convert between the released task files and the positives-only variant (TOIST, CoTDet).

    --to released: images of the positives-only files that the instances file lacks are skipped (and
    counted); every COCO object of a kept image is written, preferred ones with category_id 1.
    --to positives-only: each task file becomes coco_task_{split}{t}.json with all its images and only
    its preferred objects, category_id = task index 0..13, ids renumbered.
    """
    wanted = parse_task_numbers(tasks)
    if target == "positives-only":
        if annotations is None or positives or instances:
            raise click.UsageError("--to positives-only takes --annotations (and not --positives, --instances)")
        _to_positives_only(annotations, out, split, wanted)
        return
    if positives is None or instances is None or annotations:
        raise click.UsageError("--to released takes --positives and --instances (and not --annotations)")
    found = find_positives_only_files(positives, split)
    if wanted is not None:
        found = {k: v for k, v in found.items() if k[0] in wanted}
    if not found:
        raise input_error(positives, None, "no coco_task_{split}{t}.json files to convert")
    coco = load_instances(instances)
    results = []
    for (task, sp), path in found.items():
        data, report = convert_positives_only(read_positives_only(path, task), coco, task, sp, path)
        results.append((task, sp, data, report))
    out_dir = Path(out)
    for task, sp, data, report in results:
        if not report.images:
            click.echo(f"task {task:>2} {sp}: none of its {report.skipped_images} images is in the instances: "
                       "no file written")
            continue
        write_task_file(task_file_path(out_dir, task, sp), data)
        write_image_list(image_list_path(out_dir / "image_lists", task, sp), [img["id"] for img in data["images"]])
        click.echo(f"task {task:>2} {sp}: {report.images} images ({report.skipped_images} not in instances), "
                   f"{report.objects} objects, {report.preferred} preferred")


def _to_positives_only(annotations: str, out: str, split: str | None, wanted: list[int] | None) -> None:
    found = {k: v for k, v in find_task_files(annotations, split).items() if wanted is None or k[0] in wanted}
    if not found:
        raise input_error(annotations, None, "no task_{t}_{split}.json files to convert")
    beyond = [key for key in found if key[0] > len(POSITIVES_CATEGORY_NAMES)]
    if beyond:
        raise input_error(found[beyond[0]], None,
                          f"the positives-only variant holds tasks 1..{len(POSITIVES_CATEGORY_NAMES)} only")
    converted = {key: positives_only_data(read_task_file(path), key[0]) for key, path in found.items()}
    for (task, sp), data in converted.items():
        write_positives_only(positives_only_path(out, task, sp), data)
        click.echo(f"task {task:>2} {sp}: {len(data['images'])} images, {len(data['annotations'])} preferred objects")


@click.command()
@click.option("--annotations", type=click.Path(exists=True, file_okay=False), help="Folder of task_{t}_{split}.json.")
@click.option("--lists", type=click.Path(exists=True, file_okay=False),
              help="Folder of imgIds_task_{t}_{split}.txt: every image of a task file must be listed.")
@click.option("--votes", type=click.Path(dir_okay=False), help="Raw votes file to check.")
@click.option("--detections", type=click.Path(dir_okay=False), help="COCO detection results to check.")
@click.option("--instances", type=click.Path(dir_okay=False), help="COCO instances file to check.")
@click.option("--positives", type=click.Path(exists=True, file_okay=False),
              help="Folder of positives-only files coco_task_{split}{t}.json to check.")
@click.option("--features", type=click.Path(dir_okay=False), help="Feature file (HDF5) to check.")
def validate(annotations: str | None, lists: str | None, votes: str | None, detections: str | None,
             instances: str | None, positives: str | None, features: str | None) -> None:
    """Check dataset files; the first problem is reported as one line naming file and field."""
    if not any((annotations, votes, detections, instances, positives, features)):
        raise click.UsageError("give at least one of --annotations, --votes, --detections, --instances, "
                               "--positives, --features")
    object_ids: dict[int, set[int]] = {}
    split_images: dict[str, set[int]] = {"train": set(), "test": set()}
    if annotations:
        files = find_task_files(annotations)
        if not files:
            raise input_error(annotations, None, "no task_{t}_{split}.json files")
        for (task, sp), path in files.items():
            listed = read_image_list(image_list_path(lists, task, sp)) if lists else None
            columns = read_task_columns(path, listed)
            if not columns.image_ids.size:
                raise input_error(path, "images", f"task {task} has no images (remove the file; stats and "
                                                  "training refuse it)")
            for image, ann in zip(columns.image_id.tolist(), columns.ann_id.tolist(), strict=True):
                object_ids.setdefault(image, set()).add(ann)
            split_images[sp].update(columns.image_ids.tolist())
        click.echo(f"{annotations}: {len(files)} task files OK")
    if votes:
        parsed = read_votes(votes)
        if annotations:
            _check_votes_against(parsed, object_ids, votes)
        click.echo(f"{votes}: votes for {sum(len(v) for v in parsed.values())} task-images OK")
    if detections:
        frame = read_detections(detections)
        if annotations:
            unknown = sorted(set(frame["image_id"]) - set(object_ids))
            if unknown:
                raise input_error(detections, "image_id", f"{len(unknown)} images not in the annotations, "
                                                          f"e.g. {unknown[:3]}")
            check_detection_images(detections, frame, split_images["test"], split_images["train"])
        click.echo(f"{detections}: {len(frame)} detections OK")
    if instances:
        columns = decode_instances(read_json_bytes(instances), instances)
        click.echo(f"{instances}: {columns.image_ids.size} images, {columns.ann_id.size} objects OK")
    if positives:
        found = find_positives_only_files(positives)
        if not found:
            raise input_error(positives, None, "no coco_task_{split}{t}.json files")
        for (task, _), path in found.items():
            check_positives_only(path, task)
        click.echo(f"{positives}: {len(found)} positives-only files OK")
    if features:
        cache = FeatureCache(features)
        click.echo(f"{features}: {cache.tag.describe()} OK")


def _check_votes_against(votes: dict, object_ids: dict[int, set[int]], path: str) -> None:
    for task, images in votes.items():
        for image, annotators in images.items():
            known = object_ids.get(image)
            if known is None:
                raise input_error(path, f"{task}.{image}", "image not in the annotations")
            for annotator, objs in annotators.items():
                stray = set(objs) - known
                if stray:
                    raise input_error(path, f"{task}.{image}.{annotator}",
                                      f"objects {sorted(stray)[:3]} are not objects of image {image}")
