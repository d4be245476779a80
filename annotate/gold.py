"""Gold items: (task, image) pairs with known answers, served like any job at a set rate and never exported.

They are rows of ``items`` with the split ``gold`` (so that a (task, image) is either gold or part of
the campaign, never both), their answers in ``gold_answers``.
"""

from __future__ import annotations

from pathlib import Path

from sqlalchemy import Connection, Engine

from cocotasks.annotate.db import first, read_tx, run, scalar, sql, write_tx
from cocotasks.annotate.importer import ImportPlan, apply_import, image_row, object_row
from cocotasks.annotate.redundancy import GOLD
from cocotasks.annotate.schema import current_setting, set_setting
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


def claim_gold(conn: Connection, user_id: int, now: float, lease_seconds: float) -> int | None:
    """Lease a gold item when one is due: while the annotator's gold jobs are below rate × (jobs + 1).

    Each annotator meets the gold items in their own order; None when none is due or none is left.
    """
    rate = float(current_setting(conn, "gold_rate", "0"))
    if rate <= 0:
        return None
    done, gold = first(conn, "SELECT COUNT(*), SUM(CASE WHEN i.split = :g THEN 1 ELSE 0 END) FROM submissions s "
                       "JOIN items i ON i.id = s.item_id WHERE s.user_id = :u", {"u": user_id, "g": GOLD})
    if (gold or 0) >= rate * (done + 1):
        return None
    item_id = scalar(conn, "SELECT i.id FROM items i WHERE i.split = :g "
                     "AND NOT EXISTS (SELECT 1 FROM submissions s WHERE s.item_id = i.id AND s.user_id = :u) "
                     "ORDER BY (i.id * 7919 + :u * 104729) % 1000003, i.id LIMIT 1", {"g": GOLD, "u": user_id})
    if item_id is not None:
        run(conn, "INSERT INTO leases (item_id, user_id, expires_at) VALUES (:i, :u, :e)",
            {"i": item_id, "u": user_id, "e": now + lease_seconds})
    return item_id


def gold_answers(conn: Connection) -> dict[tuple[int, int, int], int]:
    """Known answers: ``{(task, image_id, ann_id): 0|1}``."""
    return {(t, i, a): label for t, i, a, label in conn.execute(
        sql("SELECT i.task, i.image_id, g.ann_id, g.label FROM gold_answers g JOIN items i ON i.id = g.item_id"))}
