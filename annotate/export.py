"""From votes to the dataset: raw votes, labels (majority or Dawid–Skene), soft labels, progress, the export files."""

from __future__ import annotations

import csv
import io
import math
from collections import defaultdict
from pathlib import Path

import orjson
from sqlalchemy import Connection, text

from cocotasks.aggregation import AGGREGATIONS
from cocotasks.aggregation import aggregate as aggregate_votes
from cocotasks.annotate import db
from cocotasks.annotate.accounts import users
from cocotasks.annotate.campaign import Campaign
from cocotasks.annotate.schema import GOLD, not_gold
from cocotasks.annotate.submissions import (
    NO_VOTES,
    campaign_table,
    campaign_votes,
    redundancy_settings,
    stop_rule,
    stored_model,
)
from cocotasks.io.atomic import write_json_atomic, write_text_atomic
from cocotasks.io.errors import CocoTasksError
from cocotasks.io.task_files import build_task_data, task_file_path, write_task_file
from cocotasks.io.votes import write_votes
from cocotasks.stopping import STATES, fit_model, item_states, posterior
from cocotasks.vote_table import VoteTable, consistency, nested

DEFAULT_MIN_VOTES = 3


def campaign_report(campaign: Campaign, tables: dict[str, VoteTable] | None = None) -> dict:
    """Progress per task (items, complete, votes) and per annotator, and live agreement per task (the consistency
    of the votes that count).

    ``tables``: :func:`~cocotasks.annotate.submissions.campaign_votes` when the caller has read them already (the
    admin page, for its quality table too); else read here.
    """
    k = campaign.annotators_per_item
    with db.read_tx(campaign.engine) as conn:
        per_task = [
            dict(r)
            for r in conn.execute(
                text(
                    "SELECT i.task, t.name, COUNT(*) AS items, "
                    "SUM(CASE WHEN i.done_count >= :k + i.extra THEN 1 ELSE 0 END) AS complete, "
                    "SUM(i.done_count) AS votes, SUM(:k + i.extra) AS wanted FROM items i "
                    f"JOIN tasks t ON t.number = i.task WHERE {not_gold('i')} "
                    "GROUP BY i.task, t.name ORDER BY i.task"
                ),
                {"k": k},
            ).mappings()
        ]
        table = campaign_table(campaign_votes(conn) if tables is None else tables).counted()
        yes, total = table.counts()
        agreement = {task: consistency(yes[items], total[items]) for task, items in table.task_items()}
        leased = conn.execute(text("SELECT COUNT(*) FROM leases")).scalar_one()
        budget = vote_budget(conn, k)
        states = stop_states(conn, k, table, budget["items"])
    for row in per_task:
        value = agreement.get(row["task"], math.nan)
        row["agreement"] = None if math.isnan(value) else value
    return {"annotators_per_item": k, "tasks": per_task, "annotators": users(campaign.engine), "leases": leased,
            "budget": budget, "states": states}


def stop_states(conn: Connection, k: int, table: VoteTable, items: int) -> dict | None:
    """With the stop rule on, how many of the ``items`` campaign items are settled, open and at the cap under the
    model in force, from the counted votes ``table`` (an item without any is open); None when it is off."""
    rule = stop_rule(conn, k)
    if rule is None:
        return None
    stored = stored_model(conn)
    counts = item_states(table, stored.model, rule)["state"].value_counts()
    found = {state: int(counts.get(state, 0)) for state in STATES}
    found["open"] += items - sum(found.values())
    return {"confidence": rule.confidence, "model_votes": stored.model.votes, **found}


def vote_budget(conn: Connection, k: int) -> dict:
    """Votes spent (campaign, gold, of suspended annotators) against the budget of M votes per campaign item."""
    most, target = redundancy_settings(conn, k)
    row = conn.execute(text(
        f"SELECT COUNT(*) AS spent, SUM(CASE WHEN i.split = '{GOLD}' THEN 1 ELSE 0 END) AS gold, "
        f"SUM(CASE WHEN u.suspended <> 0 AND {not_gold('i')} THEN 1 ELSE 0 END) AS suspended "
        "FROM submissions s JOIN items i ON i.id = s.item_id JOIN users u ON u.id = s.user_id")).one()
    items = conn.execute(text(f"SELECT COUNT(*) FROM items WHERE {not_gold()}")).scalar_one()
    return {"spent": row.spent, "gold": row.gold or 0, "suspended": row.suspended or 0, "items": items,
            "budget": items * most, "base": items * k, "max_annotators_per_item": most, "agreement_target": target}


def completion_rows(conn: Connection, k: int) -> list[dict]:
    """Per (task, split, image): how many annotators finished it and whether it is complete."""
    return [
        {"task": t, "split": s, "image_id": i, "votes": n, "complete": int(n >= wanted)}
        for t, s, i, n, wanted in conn.execute(
            text("SELECT task, split, image_id, done_count, :k + extra AS wanted FROM items "
                 f"WHERE {not_gold()} ORDER BY task, split, position"),
            {"k": k},
        )
    ]


def export_campaign(
    campaign: Campaign,
    annotations_dir: str | Path,
    min_votes: int = DEFAULT_MIN_VOTES,
    require_complete: bool = False,
    aggregate: str = "majority",
    votes_dir: str | Path | None = None,
) -> dict:
    """Write ``task_{t}_{split}.json`` into ``annotations_dir``, and ``soft_labels_{split}.json``,
    ``votes_{split}.json`` and ``completion.csv`` into ``votes_dir`` (default: ``annotations_dir``).

    ``majority`` (the paper): an object is preferred (``category_id`` 1) when at least ``min_votes``
    annotators chose it (one more for every two annotators beyond K); its soft label is the vote share.
    ``dawid-skene``: the most probable class under the stop rule's annotator model
    (:func:`cocotasks.stopping.fit_model`: one Dawid–Skene model fitted over the whole campaign, every (task,
    image, object) an item); its soft label is the posterior (:func:`cocotasks.stopping.posterior`). Gold items
    and suspended annotators' votes are left out. Returns a summary: files written, items and incomplete items.
    """
    k = campaign.annotators_per_item
    if aggregate not in AGGREGATIONS:
        raise CocoTasksError(f"--aggregate must be one of {', '.join(AGGREGATIONS)}, got {aggregate!r}")
    if aggregate == "majority" and not 1 <= min_votes <= k:  # (Dawid–Skene counts no votes)
        raise CocoTasksError(f"--min-votes must be between 1 and {k} (annotators per item), got {min_votes}")
    annotations_dir = Path(annotations_dir)
    votes_dir = annotations_dir if votes_dir is None else Path(votes_dir)
    with db.read_tx(campaign.engine) as conn:
        completion = completion_rows(conn, k)
        if not completion:
            raise CocoTasksError("the campaign has no items: import image lists first")
        incomplete = sum(1 for row in completion if not row["complete"])
        if require_complete and incomplete:
            raise CocoTasksError(f"{incomplete} of {len(completion)} items have fewer than {k} annotators")
        counted = {split: table.counted() for split, table in campaign_votes(conn).items() if split != GOLD}
        table = campaign_table(counted)
        # Dawid–Skene: the stop rule's annotator model (stopping.fit_model), fitted afresh on every counted vote
        labels, soft = (posterior(table, fit_model(table)) if aggregate == "dawid-skene"
                        else aggregate_votes(table, aggregate, min_votes, k))
        task_files = _task_files(conn, nested(table.keys, labels))
    how = (f"majority of {k} annotators, preferred with ≥{min_votes} votes" if aggregate == "majority"
           else f"Dawid–Skene over the campaign's votes ({k} annotators per item)")
    written = []
    for (task, split), data in task_files.items():
        path = task_file_path(annotations_dir, task, split)
        data["info"] = {
            "description": f"COCO-Tasks task {task} ({split}): {how}",
            "task": task,
            "split": split,
            "annotators_per_item": k,
            "min_votes": min_votes,
            "aggregate": aggregate,
        }
        write_task_file(path, data)
        written.append(path)
    shares = nested(table.keys, soft)
    for split in sorted({split for _, split in task_files}):
        votes = counted.get(split, NO_VOTES)
        members = set(zip(votes.task.tolist(), votes.image.tolist(), strict=True))
        path = votes_dir / f"soft_labels_{split}.json"
        write_json_atomic(path, {str(t): {str(i): {str(a): round(p, 6) for a, p in anns.items()}
                                          for i, anns in images.items() if (t, i) in members}
                                 for t, images in shares.items()})
        written.append(path)
    for split, votes in counted.items():
        if votes.n_votes:
            path = votes_dir / f"votes_{split}.json"
            write_votes(path, votes.to_votes())
            written.append(path)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=["task", "split", "image_id", "votes", "complete"], lineterminator="\n")
    writer.writeheader()
    writer.writerows(completion)
    write_text_atomic(votes_dir / "completion.csv", buffer.getvalue())
    written.append(votes_dir / "completion.csv")
    return {"files": written, "items": len(completion), "incomplete": incomplete}


def _task_files(conn: Connection, labels: dict[int, dict[int, dict[int, float]]]) -> dict[tuple[int, str], dict]:
    images: dict[int, dict] = {}
    anns_by_image: dict[int, list[dict]] = defaultdict(list)
    for image_id, coco in conn.execute(text("SELECT id, coco FROM images")):
        images[image_id] = orjson.loads(coco)
    for image_id, coco in conn.execute(text("SELECT image_id, coco FROM objects ORDER BY image_id, id")):
        anns_by_image[image_id].append(orjson.loads(coco))
    members: dict[tuple[int, str], list[int]] = defaultdict(list)
    for task, split, image_id in conn.execute(
        text(f"SELECT task, split, image_id FROM items WHERE {not_gold()} ORDER BY task, split, position")
    ):
        members[(task, split)].append(image_id)
    out = {}
    for (task, split), image_ids in members.items():
        chosen = {a: int(v) for i in image_ids for a, v in labels.get(task, {}).get(i, {}).items()}
        annotations = [ann for i in image_ids for ann in anns_by_image[i]]
        out[(task, split)] = build_task_data([images[i] for i in image_ids], annotations, chosen)
    return out
