"""One task's split read for looking at: objects, majority choice, votes, predictions matched as the evaluator does.

:class:`TaskView` is what ``cocotasks show`` draws and ``cocotasks view`` serves. Predictions are
the rows of ``task_{t}_{split}.json`` with their COCOeval outcome (IoU 0.5); the *shown*
predictions of an image are those scored at least ``min_score``. Matching is greedy by score, so
the shown ones keep the outcome they have in the evaluation; a preferred object that none of them
matched is *missed*.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from cocotasks.catalogue import load_catalogue
from cocotasks.evaluate import check_results, match_results
from cocotasks.io.errors import input_error
from cocotasks.io.jsonio import load_json
from cocotasks.io.task_files import read_task_file, task_file_path
from cocotasks.task_results import prediction_path
from cocotasks.vote_table import VoteTable, pair_agreement

IMAGE_COLUMNS = ["image_id", "objects", "preferred", "tp", "fp", "missed", "f1", "split", "intra_class"]


@dataclass
class TaskView:
    """One task and split: the task file's images and objects, and what votes and predictions add.

    ``images`` has one row per image (:data:`IMAGE_COLUMNS`): ``tp``, ``fp``, ``missed`` count the
    shown predictions' outcomes and ``f1`` = 2tp / (2tp + fp + missed) (1 when all three are 0);
    ``split`` sums 1 − pairwise agreement over the image's voted objects (NaN when none was voted on);
    ``intra_class`` counts objects of classes of which some but not all instances were chosen.
    """

    task: int
    name: str
    split: str
    data: dict
    images: pd.DataFrame
    votes: VoteTable | None
    predictions: pd.DataFrame | None
    min_score: float | None = None

    @property
    def shown_rule(self) -> str:
        """Which predictions are shown, in words."""
        if self.min_score is None:
            return "each image's top k predictions, k = objects the majority chose (at least 1)"
        return f"predictions scored ≥ {self.min_score:g}"

    def summary(self, image_id: int) -> pd.Series:
        """The image's row of ``images``."""
        if self._summaries is None:
            self._summaries = self.images.set_index("image_id")
        return self._summaries.loc[image_id]

    def has_image(self, image_id: int) -> bool:
        """Whether ``image_id`` is one of the task's images."""
        return image_id in self._images

    def image(self, image_id: int) -> dict:
        """The COCO image record of ``image_id``."""
        return self._images[image_id]

    def objects(self, image_id: int) -> list[dict]:
        """The task file's objects of ``image_id``."""
        return self._objects.get(image_id, [])

    def shown(self, image_id: int) -> pd.DataFrame:
        """The image's shown predictions (see the module), best first (empty without predictions)."""
        return self._shown.get(image_id, self._no_predictions)

    def vote_tags(self, image_id: int) -> dict[int, tuple[int, int]]:
        """The image's voted objects with their tags: ann id → (yes votes, all votes); empty without votes."""
        if self.votes is None:
            return {}
        keys = self.votes.keys  # one task's items: sorted by image
        rows = range(*np.searchsorted(keys[:, 1], [image_id, image_id + 1]).tolist())
        yes, total = self.votes.counts()
        return {int(keys[r, 2]): (int(yes[r]), int(total[r])) for r in rows}

    def missed(self, image_id: int) -> list[int]:
        """Preferred (non-crowd) objects of the image that no shown prediction matched."""
        hit = set(self.shown(image_id).query("outcome == 'tp'")["ann_id"])
        return [a["id"] for a in self.objects(image_id)
                if a["category_id"] == 1 and not a.get("iscrowd") and a["id"] not in hit]

    def __post_init__(self) -> None:
        self._images = {img["id"]: img for img in self.data["images"]}
        self._objects: dict[int, list[dict]] = {}
        for ann in self.data["annotations"]:
            self._objects.setdefault(ann["image_id"], []).append(ann)
        self._summaries: pd.DataFrame | None = None
        self._no_predictions = pd.DataFrame(columns=["image_id", "bbox", "score", "outcome", "ann_id"])
        self._shown: dict[int, pd.DataFrame] = {}
        if self.predictions is not None:
            ranked = self.predictions.sort_values("score", ascending=False, kind="stable")
            if self.min_score is not None:
                ranked = ranked[ranked["score"] >= self.min_score]
            for image_id, rows in ranked.groupby("image_id", sort=False):
                k = max(1, sum(a["category_id"] == 1 for a in self.objects(int(image_id))))
                self._shown[int(image_id)] = rows if self.min_score is not None else rows.head(k)


def load_task_view(annotations: str | Path, task: int, split: str = "test", predictions: str | Path | None = None,
                   votes: VoteTable | None = None, min_score: float | None = None,
                   votes_file: str | Path = "votes") -> TaskView:
    """Read ``task_{task}_{split}.json`` and, when given, the task's votes (read from ``votes_file``) and
    prediction file."""
    path = task_file_path(annotations, task, split)
    if not path.is_file():
        raise input_error(path, None, f"no annotations for task {task} ({split})")
    data = read_task_file(path)
    catalogue = load_catalogue()
    name = catalogue[task].name if task in catalogue.numbers else f"task {task}"
    counts = _task_votes(votes, task, data, votes_file) if votes is not None else None
    wanted = predictions is not None and bool(data["images"])  # a task without images needs no predictions
    matched = _matched_predictions(predictions, task, split, data) if wanted else None
    view = TaskView(task, name, split, data, pd.DataFrame(columns=IMAGE_COLUMNS), counts, matched, min_score)
    view.images = _image_summary(view)
    return view


def _task_votes(votes: VoteTable, task: int, data: dict, path: str | Path) -> VoteTable:
    """The votes of ``task`` on the task file's images; a vote on an object the file lacks is an error."""
    image_ids = np.array([img["id"] for img in data["images"]], dtype=np.int64)
    table = votes.select((votes.task == task) & np.isin(votes.image, image_ids))
    known = np.array([a["id"] for a in data["annotations"]], dtype=np.int64)
    unknown = np.setdiff1d(table.keys[:, 2], known)
    if len(unknown):
        raise input_error(path, f"{task}", f"votes on object {unknown[0]}, which is not in task {task}'s annotations")
    return table


def _matched_predictions(directory: str | Path, task: int, split: str, data: dict) -> pd.DataFrame:
    path = prediction_path(directory, task, split)
    if not path.is_file():
        raise input_error(path, None, f"no predictions for task {task} ({split})")
    results = check_results(load_json(path), {img["id"] for img in data["images"]}, path)
    matched = match_results(data, results)
    matched["bbox"] = [list(map(float, r["bbox"])) for r in results]
    return matched[matched["outcome"].isin(["tp", "fp", "ignored"])].reset_index(drop=True)


def _image_summary(view: TaskView) -> pd.DataFrame:
    rows = []
    for image_id in sorted(view._images):
        objects = view.objects(image_id)
        preferred = sum(a["category_id"] == 1 for a in objects)
        outcomes = view.shown(image_id)["outcome"].value_counts()
        tp, fp = int(outcomes.get("tp", 0)), int(outcomes.get("fp", 0))
        missed = len(view.missed(image_id)) if view.predictions is not None else 0
        wrong = fp + missed
        f1 = 2 * tp / (2 * tp + wrong) if tp + wrong else 1.0
        tags = view.vote_tags(image_id) if view.votes is not None else None
        rows.append([image_id, len(objects), preferred, tp, fp, missed, f1, _split(tags, objects),
                     _intra_class(objects)])
    frame = pd.DataFrame(rows, columns=IMAGE_COLUMNS)
    if view.predictions is None:
        frame[["tp", "fp", "missed", "f1"]] = np.nan
    return frame


def _split(votes: dict[int, tuple[int, int]] | None, objects: list[dict]) -> float:
    if votes is None:
        return float("nan")
    counts = np.array([votes[a["id"]] for a in objects if a["id"] in votes], dtype=np.int64).reshape(-1, 2)
    if not len(counts):
        return float("nan")  # nobody voted on this image
    disagreement = 1.0 - pair_agreement(counts[:, 1], counts[:, 0])
    return float(np.nansum(disagreement))


def _intra_class(objects: list[dict]) -> int:
    chosen: dict[int, list[int]] = {}
    for a in objects:
        chosen.setdefault(a["COCO_category_id"], []).append(a["category_id"])
    return sum(len(labels) for labels in chosen.values() if 0 < sum(labels) < len(labels))


def gallery_rows(view: TaskView, limit: int) -> dict[str, list[int]]:
    """Image ids per gallery row: the model's best and worst images, and where annotators split most.

    Best: highest ``f1`` (then most true positives) among images with a true positive, worst: lowest
    (then most errors) among images with a preferred object or a shown prediction. Without predictions and votes: the
    images with the most choices within a class.
    """
    images = view.images
    rows: dict[str, list[int]] = {}
    if view.predictions is not None:
        busy = images[images["tp"] + images["fp"] + images["missed"] > 0]  # something to get right or wrong
        images = busy if len(busy) else images
        right = images[images["tp"] > 0]  # an image without a true positive is nothing the model got right
        right = right.assign(key=-right["f1"], tie=-right["tp"])
        wrong = images.assign(key=images["f1"], tie=-(images["fp"] + images["missed"]))
        rows["model gets most right"] = _top(right, limit)
        rows["model gets most wrong"] = _top(wrong[~wrong["image_id"].isin(rows["model gets most right"])], limit)
    images = view.images
    if view.votes is not None:
        rows["annotators split most"] = _top(images.assign(key=-images["split"], tie=-images["preferred"]), limit)
    if not rows:
        rows["choices within a class"] = _top(images.assign(key=-images["intra_class"], tie=-images["preferred"]),
                                              limit)
    return rows


def _top(frame: pd.DataFrame, limit: int) -> list[int]:
    ordered = frame.sort_values(["key", "tie", "image_id"], kind="stable")
    return [int(i) for i in ordered["image_id"].head(limit)]
