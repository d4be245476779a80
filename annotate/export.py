"""From votes to the dataset: raw votes, labels (majority or Dawid–Skene), soft labels, progress, the export files."""

from __future__ import annotations

import csv
import io
from collections import defaultdict
from pathlib import Path

import orjson
from sqlalchemy import Connection, text

from cocotasks.aggregation import AGGREGATIONS, VoteTable, nested
from cocotasks.aggregation import aggregate as aggregate_votes
from cocotasks.annotate import db
from cocotasks.annotate.redundancy import redundancy_settings
from cocotasks.annotate.store import Store
from cocotasks.io.atomic import write_json_atomic, write_text_atomic
from cocotasks.io.errors import CocoTasksError
from cocotasks.io.task_files import build_task_data, task_file_path, write_task_file
from cocotasks.io.votes import Votes, write_votes
from cocotasks.vote_tally import task_agreement

DEFAULT_MIN_VOTES = 3


def collect_votes(conn: Connection, gold: bool = False, suspended: bool = False) -> dict[str, Votes]:
    """Raw votes per split, ``{split: {task: {image_id: {annotator: {ann_id: 0|1}}}}}``.

    Every submission votes on every selectable (non-crowd) object of its image: 1 chosen, 0 not.
    Campaign items only, from annotators who are not suspended; ``gold``: the gold items' votes instead
    (split ``gold``); ``suspended``: suspended annotators' votes too.
    """
    selectable: dict[int, list[int]] = defaultdict(list)
    for ann_id, image_id in conn.execute(text("SELECT id, image_id FROM objects WHERE iscrowd = 0 ORDER BY id")):
        selectable[image_id].append(ann_id)
    out: dict[str, Votes] = {}
    rows = conn.execute(
        text(
            "SELECT i.split, i.task, i.image_id, u.name, s.selected FROM submissions s "
            "JOIN items i ON i.id = s.item_id JOIN users u ON u.id = s.user_id "
            f"WHERE i.split {'=' if gold else '<>'} 'gold' {'' if suspended else 'AND u.suspended = 0'} "
            "ORDER BY i.split, i.task, i.position, u.name"
        )
    )
    for split, task, image_id, name, selected in rows:
        chosen = set(orjson.loads(selected))
        ballot = {ann: int(ann in chosen) for ann in selectable[image_id]}
        out.setdefault(split, {}).setdefault(task, {}).setdefault(image_id, {})[name] = ballot
    return out


def merge_splits(votes_by_split: dict[str, Votes]) -> Votes:
    """One votes mapping over all splits."""
    merged: Votes = {}
    for votes in votes_by_split.values():
        for task, images in votes.items():
            merged.setdefault(task, {}).update(images)
    return merged


def without_annotators(votes_by_split: dict[str, Votes], names: set[str]) -> dict[str, Votes]:
    """The votes without those of the annotators ``names`` (images left with no vote dropped)."""
    out: dict[str, Votes] = {}
    for split, votes in votes_by_split.items():
        for task, images in votes.items():
            for image_id, ballots in images.items():
                kept = {name: ballot for name, ballot in ballots.items() if name not in names}
                if kept:
                    out.setdefault(split, {}).setdefault(task, {})[image_id] = kept
    return out


def campaign_report(store: Store, votes: dict[str, Votes] | None = None) -> dict:
    """Progress per task (items, complete, votes) and per annotator, and live agreement per task.

    ``votes``: the campaign's votes with suspended annotators' (``collect_votes(conn, suspended=True)``)
    when the caller has read them already (the admin page, for its quality table too); else read here.
    """
    k = store.annotators_per_item
    with db.read_tx(store.engine) as conn:
        per_task = [
            dict(r)
            for r in conn.execute(
                text(
                    "SELECT i.task, t.name, COUNT(*) AS items, "
                    "SUM(CASE WHEN i.done_count >= :k + i.extra THEN 1 ELSE 0 END) AS complete, "
                    "SUM(i.done_count) AS votes, SUM(:k + i.extra) AS wanted FROM items i "
                    "JOIN tasks t ON t.number = i.task WHERE i.split <> 'gold' "
                    "GROUP BY i.task, t.name ORDER BY i.task"
                ),
                {"k": k},
            ).mappings()
        ]
        if votes is None:
            counted = collect_votes(conn)  # suspended annotators left out by the query
        else:
            suspended = set(conn.execute(text("SELECT name FROM users WHERE suspended = 1")).scalars())
            counted = without_annotators(votes, suspended)
        agreement = {task: task_agreement(images) for task, images in merge_splits(counted).items()}
        leased = conn.execute(text("SELECT COUNT(*) FROM leases")).scalar_one()
        budget = vote_budget(conn, k)
    for row in per_task:
        row["agreement"] = agreement.get(row["task"])
    return {"annotators_per_item": k, "tasks": per_task, "annotators": store.users(), "leases": leased,
            "budget": budget}


def vote_budget(conn: Connection, k: int) -> dict:
    """Votes spent (campaign, gold, of suspended annotators) against the budget of M votes per campaign item."""
    most, target = redundancy_settings(conn, k)
    row = conn.execute(text(
        "SELECT COUNT(*) AS spent, SUM(CASE WHEN i.split = 'gold' THEN 1 ELSE 0 END) AS gold, "
        "SUM(CASE WHEN u.suspended = 1 AND i.split <> 'gold' THEN 1 ELSE 0 END) AS suspended "
        "FROM submissions s JOIN items i ON i.id = s.item_id JOIN users u ON u.id = s.user_id")).one()
    items = conn.execute(text("SELECT COUNT(*) FROM items WHERE split <> 'gold'")).scalar_one()
    return {"spent": row.spent, "gold": row.gold or 0, "suspended": row.suspended or 0, "items": items,
            "budget": items * most, "base": items * k, "max_annotators_per_item": most, "agreement_target": target}


def completion_rows(conn: Connection, k: int) -> list[dict]:
    """Per (task, split, image): how many annotators finished it and whether it is complete."""
    return [
        {"task": t, "split": s, "image_id": i, "votes": n, "complete": int(n >= wanted)}
        for t, s, i, n, wanted in conn.execute(
            text("SELECT task, split, image_id, done_count, :k + extra AS wanted FROM items "
                 "WHERE split <> 'gold' ORDER BY task, split, position"),
            {"k": k},
        )
    ]


def export_campaign(
    store: Store,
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
    ``dawid-skene``: the most probable class of one Dawid–Skene model fitted over the whole campaign
    (every (task, image, object) an item); its soft label is the posterior. Gold items and suspended
    annotators' votes are left out. Returns a summary: files written, items and incomplete items.
    """
    k = store.annotators_per_item
    if not 1 <= min_votes <= k:
        raise CocoTasksError(f"--min-votes must be between 1 and {k} (annotators per item), got {min_votes}")
    if aggregate not in AGGREGATIONS:
        raise CocoTasksError(f"--aggregate must be one of {', '.join(AGGREGATIONS)}, got {aggregate!r}")
    annotations_dir = Path(annotations_dir)
    votes_dir = annotations_dir if votes_dir is None else Path(votes_dir)
    with db.read_tx(store.engine) as conn:
        completion = completion_rows(conn, k)
        if not completion:
            raise CocoTasksError("the campaign has no items: import image lists first")
        incomplete = sum(1 for row in completion if not row["complete"])
        if require_complete and incomplete:
            raise CocoTasksError(f"{incomplete} of {len(completion)} items have fewer than {k} annotators")
        votes_by_split = collect_votes(conn)
        table = VoteTable.from_votes(merge_splits(votes_by_split))
        labels, soft = aggregate_votes(table, aggregate, min_votes, k)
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
        members = {(t, i) for t, images in votes_by_split.get(split, {}).items() for i in images}
        path = votes_dir / f"soft_labels_{split}.json"
        write_json_atomic(path, {str(t): {str(i): {str(a): round(p, 6) for a, p in anns.items()}
                                          for i, anns in images.items() if (t, i) in members}
                                 for t, images in shares.items()})
        written.append(path)
    for split, votes in votes_by_split.items():
        path = votes_dir / f"votes_{split}.json"
        write_votes(path, votes)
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
        text("SELECT task, split, image_id FROM items WHERE split <> 'gold' ORDER BY task, split, position")
    ):
        members[(task, split)].append(image_id)
    out = {}
    for (task, split), image_ids in members.items():
        chosen = {a: int(v) for i in image_ids for a, v in labels.get(task, {}).get(i, {}).items()}
        annotations = [ann for i in image_ids for ann in anns_by_image[i]]
        out[(task, split)] = build_task_data([images[i] for i in image_ids], annotations, chosen)
    return out
