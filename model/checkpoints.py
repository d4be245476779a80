"""Training checkpoints: ``checkpoint_epoch{N}.pt`` per epoch, with everything needed to resume or predict.

A checkpoint is a ``torch.save`` dict: the estimator state (model settings, training settings, seed,
tasks, network and optimiser states, epochs done, loss history) plus ``run`` (the run's config),
``catalogue`` (the tasks' catalogue entries), ``class_map`` (one-hot slot -> COCO class) and
``feature_tag`` (the features trained on, or None).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import NamedTuple

import torch

from cocotasks.catalogue import load_catalogue
from cocotasks.categories import coco_categories
from cocotasks.io.atomic import atomic_path
from cocotasks.io.errors import CocoTasksError, input_error
from cocotasks.io.feature_file import FeatureCache, FeatureTag
from cocotasks.model.ggnn_estimator import STATE_FORMAT, GGNNEstimator
from cocotasks.split import SplitData, load_split

CHECKPOINT_RE = re.compile(r"^checkpoint_epoch(\d+)\.pt$")


def class_map() -> dict[int, dict]:
    """One-hot slot -> ``{"id", "name"}`` of the COCO class (slot = id − 1)."""
    return {c["id"] - 1: {"id": c["id"], "name": c["name"]} for c in coco_categories()}


def checkpoint_path(directory: str | Path, epoch: int) -> Path:
    """Path of the checkpoint written after ``epoch`` (1-based)."""
    return Path(directory) / f"checkpoint_epoch{epoch}.pt"


def latest_checkpoint(directory: str | Path) -> Path | None:
    """The checkpoint of the highest epoch in ``directory``, None when there is none."""
    found = [(int(m.group(1)), p) for p in Path(directory).glob("checkpoint_epoch*.pt")
             if (m := CHECKPOINT_RE.match(p.name))]
    return max(found)[1] if found else None


def save_checkpoint(directory: str | Path, estimator: GGNNEstimator, run: dict, feature_tag: dict | None) -> Path:
    """Write the checkpoint of the estimator's last finished epoch (atomically)."""
    catalogue = load_catalogue()
    entries = [t for t in catalogue.to_json()["tasks"] if t["number"] in estimator.tasks_]
    payload = {**estimator.state_dict(), "run": run, "catalogue": entries, "class_map": class_map(),
               "feature_tag": feature_tag}
    path = checkpoint_path(directory, estimator.epochs_done_)
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)
    return path


def load_checkpoint(path: str | Path, mmap: bool = False) -> dict:
    """Read a checkpoint; anything else is a one-line error.

    ``mmap``: map the tensors from the file instead of reading them, for a caller that only wants the
    small fields (``run``, ``tasks``, ...): a fraction of a full read, and still what the file holds now.
    """
    path = Path(path)
    if not path.is_file():
        raise input_error(path, None, "checkpoint not found")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True, mmap=mmap)
    except Exception as exc:  # torch raises many types for a damaged or foreign file
        raise input_error(path, None, f"not a readable checkpoint ({type(exc).__name__})") from None
    if not isinstance(payload, dict) or payload.get("format") != STATE_FORMAT:
        raise input_error(path, "format", f"not a {STATE_FORMAT} checkpoint")
    return payload


class Fitted(NamedTuple):
    """What :func:`load_fitted` gives: the split (its task files, detections and masks with it) and the
    fitted estimator."""

    data: SplitData
    estimator: GGNNEstimator


def load_fitted(checkpoint: str | Path, annotations: str | Path, split: str, features: str | Path | None = None,
                detections: str | Path | None = None, images_dir: str | Path | None = None,
                device: str = "cpu", tasks: list[int] | None = None) -> Fitted:
    """A checkpoint's fitted estimator and the split it should read (its tasks, or those of ``tasks``
    it learned; checked features)."""
    state = load_checkpoint(checkpoint)
    unknown = sorted(set(tasks or ()) - set(state["tasks"]))
    if unknown:
        raise CocoTasksError(f"--tasks: {checkpoint} was not trained on tasks {unknown} (it has {state['tasks']})")
    finetuned = state.get("finetune") is not None
    cache = None
    if state.get("feature_tag") is not None:
        if features is None:
            raise CocoTasksError(f"{checkpoint}: the model reads cached features; give --features")
        cache = FeatureCache(features)
        cache.check_tag(FeatureTag(**state["feature_tag"]), f"checkpoint {checkpoint}")
    if finetuned and images_dir is None:
        raise CocoTasksError(f"{checkpoint}: the backbone was fine-tuned; give --images")
    data = load_split(annotations, split, features=cache, tasks=tasks or state["tasks"], detections=detections,
                      images_dir=images_dir if finetuned else None)
    return Fitted(data, GGNNEstimator.from_state_dict(state, device=device))
