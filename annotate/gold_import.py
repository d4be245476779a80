"""Importing gold items (``annotate import-gold``): released-format task files as known answers, all or nothing."""

from __future__ import annotations

from pathlib import Path

from sqlalchemy import Engine

from cocotasks.annotate.db import read_tx, set_setting, sql, write_tx
from cocotasks.annotate.importer import ImportPlan, apply_import, image_row, object_row
from cocotasks.annotate.schema import GOLD
from cocotasks.catalogue import load_catalogue
from cocotasks.io.errors import CocoTasksError, input_error
from cocotasks.io.task_files import find_task_files, read_task_file

DEFAULT_GOLD_RATE = 0.05


def import_gold(engine: Engine, annotations: str | Path, images_dir: str | Path | None = None,
                rate: float = DEFAULT_GOLD_RATE) -> dict[str, int]:
    """Import every (task, image) of the released-format task files in ``annotations`` as gold; all or nothing.

    Images already in the campaign are reused; others need their files in ``images_dir``. Sets the
    gold rate (the share of each annotator's jobs that are gold). Returns counts of what was added.
    """
    if not 0 < rate < 1:
        raise CocoTasksError(f"--rate must be between 0 and 1, got {rate}")
    files = find_task_files(annotations)
    if not files:
        raise input_error(annotations, None, "no task files task_{t}_{train|test}.json")
    with read_tx(engine) as conn:
        have_images = set(conn.execute(sql("SELECT id FROM images")).scalars())
    plan, answers = ImportPlan(), []
    for (task, _split), path in files.items():
        data = read_task_file(path)
        for position, image in enumerate(data["images"]):
            plan.items.append({"task": task, "image_id": image["id"], "split": GOLD, "position": position})
            if image["id"] not in have_images:
                if images_dir is None:
                    raise input_error(path, f"images[{position}]", f"image {image['id']} is not in the campaign: "
                                      "give --images DIR to import it")
                plan.images.append(image_row(image, Path(images_dir), path))
                have_images.add(image["id"])
        by_id = {image["id"]: image for image in data["images"]}
        for index, ann in enumerate(data["annotations"]):
            coco = {k: v for k, v in ann.items() if k != "COCO_category_id"} | {"category_id": ann["COCO_category_id"]}
            plan.objects.append(object_row(coco, by_id[ann["image_id"]], path, index))
            if not ann["iscrowd"]:
                answers.append((task, ann["image_id"], ann["id"], int(ann["category_id"])))
    plan.tasks = [{"number": t.number, "name": t.name, "prompt": t.prompt}
                  for t in load_catalogue().select(sorted({task for task, _ in files}))]
    with write_tx(engine) as conn:
        clash = [(i["task"], i["image_id"]) for i in plan.items if conn.execute(
            sql("SELECT split FROM items WHERE task = :t AND image_id = :i AND split <> :g"),
            {"t": i["task"], "i": i["image_id"], "g": GOLD}).first() is not None]
    if clash:
        task, image_id = clash[0]
        raise CocoTasksError(f"task {task} image {image_id} is a campaign item: gold items must be other (task, image) "
                             f"pairs ({len(clash)} clash)")
    added = apply_import(engine, plan)
    with write_tx(engine) as conn:
        ids = {(t, i): n for n, t, i in conn.execute(sql("SELECT id, task, image_id FROM items WHERE split = :g"),
                                                     {"g": GOLD})}
        conn.execute(sql("DELETE FROM gold_answers WHERE item_id IN (SELECT id FROM items WHERE split = :g)"),
                     {"g": GOLD})
        conn.execute(sql("INSERT INTO gold_answers (item_id, ann_id, label) VALUES (:i, :a, :l)"),
                     [{"i": ids[(t, i)], "a": a, "l": label} for t, i, a, label in answers])
        set_setting(conn, "gold_rate", repr(rate))
    return {"gold items": len(plan.items), "answers": len(answers), "images": added["images"]}
