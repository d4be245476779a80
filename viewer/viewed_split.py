"""What the viewer serves, read once at start: every (task, image) of a split with its filter facts and overlays.

Built on :class:`cocotasks.task_view.TaskView` (the same reading, matching and counts
as ``cocotasks show``); outlines come from :func:`cocotasks.overlays.display_polygons`, as in the
annotation app.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

from cocotasks.categories import category_by_id
from cocotasks.io.errors import input_error
from cocotasks.io.task_files import find_task_files
from cocotasks.overlays import MaskError, display_polygons
from cocotasks.split import resolve_image_paths
from cocotasks.task_view import TaskView, load_task_view
from cocotasks.vote_table import read_vote_table

AGREEMENTS = ("unanimous", "split")
OUTCOMES = {
    "right": "all right (no false positive, nothing missed)",
    "wrong": "some error",
    "fp": "a false positive",
    "missed": "a missed preferred object",
}


@dataclass(frozen=True)
class Item:
    """One (task, image) with the facts the filters ask about."""

    task: int
    image_id: int
    classes: frozenset[int]
    agreement: str | None
    fp: int | None
    missed: int | None

    def outcome_is(self, outcome: str) -> bool:
        """Whether the model's shown predictions on this item have ``outcome`` (an :data:`OUTCOMES` key)."""
        if self.fp is None:
            return False
        return {"right": self.fp == 0 and self.missed == 0, "wrong": self.fp + self.missed > 0,
                "fp": self.fp > 0, "missed": self.missed > 0}[outcome]


class ViewedSplit:
    """Every (task, image) of ``split`` in ``annotations``, with votes and predictions when given."""

    def __init__(self, annotations: str | Path, images_dir: str | Path, split: str = "test",
                 predictions: str | Path | None = None, votes: str | Path | None = None,
                 min_score: float | None = None) -> None:
        tasks = [t for t, _ in find_task_files(annotations, split)]
        if not tasks:
            raise input_error(annotations, None, f"no task_*_{split}.json files")
        vote_table = read_vote_table(votes) if votes is not None else None
        views = [load_task_view(annotations, t, split, predictions, vote_table, min_score, votes or "votes")
                 for t in tasks]
        self.views: dict[int, TaskView] = {v.task: v for v in views if not v.images.empty}
        self.split, self.has_votes, self.has_predictions = split, votes is not None, predictions is not None
        self.images_root = Path(images_dir).resolve()
        records = {img["id"]: img for v in self.views.values() for img in v.data["images"]}
        ids = sorted(records)
        self.image_paths = dict(zip(ids, resolve_image_paths(images_dir, [records[i]["file_name"] for i in ids]),
                                    strict=True))
        self.items = [self._item(view, int(row.image_id)) for view in self.views.values()
                      for row in view.images.itertuples(index=False)]

    def _item(self, view: TaskView, image_id: int) -> Item:
        summary = view.summary(image_id)
        split = float(summary["split"])
        agreement = None if math.isnan(split) else ("split" if split > 0 else "unanimous")
        known = view.predictions is not None
        return Item(view.task, image_id, frozenset(a["COCO_category_id"] for a in view.objects(image_id)), agreement,
                    int(summary["fp"]) if known else None, int(summary["missed"]) if known else None)

    def select(self, task: int | None = None, category: int | None = None, agreement: str | None = None,
               outcome: str | None = None) -> list[Item]:
        """The items passing every filter given (None: no filter), by task then image id."""
        return [i for i in self.items if (task is None or i.task == task)
                and (category is None or category in i.classes)
                and (agreement is None or i.agreement == agreement)
                and (outcome is None or i.outcome_is(outcome))]

    def facets(self) -> dict:
        """The choices each filter offers: tasks, COCO classes present, agreements, outcomes."""
        names = category_by_id()
        classes = sorted({c for i in self.items for c in i.classes})
        return {
            "tasks": [{"number": v.task, "name": v.name, "images": len(v.images)} for v in self.views.values()],
            "classes": [{"id": c, "name": names.get(c, {"name": f"class {c}"})["name"]} for c in classes],
            "agreements": list(AGREEMENTS) if self.has_votes else [],
            "outcomes": [{"key": k, "label": v} for k, v in OUTCOMES.items()] if self.has_predictions else [],
            "split": self.split,
        }

    def image_file(self, image_id: int) -> Path | None:
        """The image's file when it lies inside the images folder; None otherwise (or when unknown)."""
        path = self.image_paths.get(image_id)
        if path is None:
            return None
        resolved = path.resolve()
        return resolved if resolved.is_file() and resolved.is_relative_to(self.images_root) else None

    @functools.lru_cache(maxsize=256)  # noqa: B019 - one per app, kept for the app's life
    def item_json(self, task: int, image_id: int) -> dict | None:
        """The page's view of one (task, image): image, objects with outlines and votes, predictions."""
        view = self.views.get(task)
        if view is None or not view.has_image(image_id):
            return None
        record = view.image(image_id)
        names = category_by_id()
        missed = set(view.missed(image_id)) if view.predictions is not None else set()
        objects = []
        tags = view.vote_tags(image_id)
        for obj in view.objects(image_id):
            try:
                polygons = display_polygons(obj["segmentation"], record["height"], record["width"])
            except MaskError as exc:
                raise input_error(f"task_{task}_{view.split}.json", f"annotation {obj['id']}.segmentation",
                                  str(exc)) from None
            votes = tags.get(obj["id"])
            objects.append({"id": obj["id"], "category": names.get(obj["COCO_category_id"], {"name": "?"})["name"],
                            "crowd": bool(obj.get("iscrowd")), "polygons": polygons,
                            "chosen": obj["category_id"] == 1, "votes": list(votes) if votes else None,
                            "missed": obj["id"] in missed})
        shown = view.shown(image_id)
        predictions = [{"bbox": r.bbox, "score": round(float(r.score), 4), "outcome": r.outcome,
                        "ann_id": int(r.ann_id)} for r in shown.itertuples(index=False)]
        return {"task": {"number": task, "name": view.name}, "split": view.split,
                "image": {"id": image_id, "width": record["width"], "height": record["height"],
                          "file_name": record["file_name"]},
                "objects": objects, "predictions": predictions if view.predictions is not None else None,
                "shown": view.shown_rule}
