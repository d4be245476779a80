"""Per-task image lists: draw them (``cocotasks sample``) and check the strata of existing ones."""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from tqdm import tqdm

from cocotasks.catalogue import Catalogue, Task, load_catalogue
from cocotasks.io.errors import CocoTasksError, input_error
from cocotasks.io.image_lists import (
    SPLITS,
    find_image_list_tasks,
    image_list_path,
    read_image_list,
    read_image_lists,
    write_image_list,
)
from cocotasks.sampling.draw import SHORTFALL_RULE, TaskSample, sample_task_images
from cocotasks.sampling.manifest import describe_catalogue, merged_manifest, tool_versions, write_manifest
from cocotasks.sampling.pool import ImagePool, merge_pools, read_pool
from cocotasks.sampling.strata import DEFAULT_MIX, IMAGE_CLASSES, STRATA, check_mix, classify_images

if TYPE_CHECKING:
    import pandas as pd

DEFAULT_PER_TASK = {"train": 3600, "test": 900}  # paper §3
OVERLAP_POLICIES = ("refuse", "exclude", "allow")
RNG_RULE = "numpy default_rng([seed, task]); strata drawn in order, each by Generator.choice without replacement"


@dataclass(frozen=True)
class SamplingResult:
    """The samples of one split, this split's manifest entry, and the files written (if any)."""

    split: str
    samples: dict[int, TaskSample]
    manifest: dict
    warnings: list[str] = field(default_factory=list)
    written: list[Path] = field(default_factory=list)

    @property
    def image_lists(self) -> dict[int, list[int]]:
        """Task number -> sorted image ids."""
        return {t: s.image_ids.tolist() for t, s in self.samples.items()}


def sample_image_lists(
    instances: str | Path | ImagePool,
    split: str,
    *,
    per_task: int | None = None,
    seed: int = 0,
    tasks: Sequence[int] | None = None,
    catalogue: str | Path | Catalogue | None = None,
    mix: Sequence[float] = DEFAULT_MIX,
    out: str | Path | None = None,
    strict: bool = False,
    other_split_lists: str | Path | None = None,
    overlap: str = "refuse",
    progress: bool = False,
) -> SamplingResult:
    """Draw the biased image sample of every task of one split (``cocotasks sample``).

    ``per_task`` defaults to the paper's 3,600 (train) / 900 (test). The other split's lists are
    looked for in ``other_split_lists`` (default: ``out``); pool images already listed there are an
    error (``overlap="refuse"``), dropped from the pool (``"exclude"``) or kept (``"allow"``). With
    ``strict`` a stratum shortfall is an error. When ``out`` is given the lists and
    ``sampling_manifest.json`` are written there, and only once every check has passed.
    """
    if split not in SPLITS:
        raise CocoTasksError(f"--split: expected one of {list(SPLITS)}, got {split!r}")
    if overlap not in OVERLAP_POLICIES:
        raise CocoTasksError(f"overlap: expected one of {list(OVERLAP_POLICIES)}, got {overlap!r}")
    per_task = DEFAULT_PER_TASK[split] if per_task is None else int(per_task)
    mix = check_mix(mix)
    catalogue_path = None if catalogue is None or isinstance(catalogue, Catalogue) else Path(catalogue)
    cat = catalogue if isinstance(catalogue, Catalogue) else load_catalogue(catalogue_path)
    selected = cat.select(None if tasks is None else list(dict.fromkeys(tasks)))
    if out is not None and Path(out).exists() and not Path(out).is_dir():
        raise input_error(out, None, "is not a directory")

    whole = instances if isinstance(instances, ImagePool) else read_pool(instances, progress=progress)
    other_dir = other_split_lists if other_split_lists is not None else out
    pool, other = _apply_other_split(whole, split, other_dir, overlap, explicit=other_split_lists is not None)

    samples: dict[int, TaskSample] = {}
    for task in tqdm(selected, desc=f"sampling {split}", unit="task", disable=None if progress else True):
        samples[task.number] = sample_task_images(pool, task, per_task, seed, mix)
    warnings = [line for s in samples.values() for line in s.shortfall_messages()]
    earlier = find_image_list_tasks(out, split) if out is not None and Path(out).is_dir() else []
    stale = sorted(set(earlier) - set(samples))
    if strict and warnings:
        more = f" (and {len(warnings) - 1} more)" if len(warnings) > 1 else ""
        raise CocoTasksError(f"--strict: {warnings[0]}{more}")

    entry = {
        "tool": tool_versions(),
        "instances": {
            "path": whole.source,
            "sha256": whole.sha256,
            "images": whole.size,
            "non_crowd_objects": whole.objects,
            "crowd_objects": whole.crowd_objects,
        },
        "pool_images": pool.size,
        "other_split": other,
        "seed": seed,
        "per_task": per_task,
        "mix": dict(zip(STRATA, mix, strict=True)),
        "strict": strict,
        "rng": RNG_RULE,
        "shortfall_rule": SHORTFALL_RULE,
        "catalogue": describe_catalogue(cat, catalogue_path),
        "tasks": {str(t): _task_entry(s, split) for t, s in samples.items()},
    }
    written: list[Path] = []
    if out is not None:
        manifest = merged_manifest(out, split, entry)
        for t, s in samples.items():
            write_image_list(image_list_path(out, t, split), s.image_ids.tolist())
            written.append(image_list_path(out, t, split))
        written.append(write_manifest(out, manifest))
        if stale:
            warnings.append(f"{out} still holds {split} lists of tasks {stale} from an earlier run; "
                            "the manifest no longer describes them")
    return SamplingResult(split, samples, entry, warnings, written)


def _task_entry(sample: TaskSample, split: str) -> dict:
    text = "".join(f"{i}\n" for i in sample.image_ids.tolist()).encode()
    return {
        "name": sample.task.name,
        "supercategories": list(sample.task.supercategories),
        "useful_category_ids": sorted(sample.task.useful_category_ids),
        "list": image_list_path(".", sample.task.number, split).name,
        "list_sha256": hashlib.sha256(text).hexdigest(),
        "images": int(sample.image_ids.size),
        "strata": {s.name: s.to_json() for s in sample.strata},
    }


def _apply_other_split(
    pool: ImagePool, split: str, directory: str | Path | None, overlap: str, explicit: bool
) -> tuple[ImagePool, dict]:
    """Check the pool against the other split's lists and apply the overlap policy."""
    other_split = "test" if split == "train" else "train"
    info: dict = {"split": other_split, "lists": None, "images": 0, "shared_with_pool": 0, "policy": overlap}
    if directory is None:
        return pool, info
    if not Path(directory).is_dir():
        if explicit:
            raise input_error(directory, None, "other split's list directory not found")
        return pool, info
    lists = read_image_lists(directory, other_split, find_image_list_tasks(directory, other_split))
    other_ids = np.unique(np.fromiter((i for ids in lists.values() for i in ids), dtype=np.int64))
    shared = other_ids[pool.index_of(other_ids) >= 0]
    info.update(lists=str(directory), images=int(other_ids.size), shared_with_pool=int(shared.size))
    if shared.size and overlap == "refuse":
        raise input_error(
            pool.source,
            "images",
            f"{shared.size} pool images are already in the {other_split} lists of {directory}; "
            "pass --exclude-other-split to leave them out of this split, or --allow-overlap to keep them",
        )
    if shared.size and overlap == "exclude":
        info["excluded"] = int(shared.size)
        pool = pool.without(shared)
    return pool, info


def check_image_lists(
    lists: str | Path,
    instances: str | Path | ImagePool | Iterable[str | Path],
    *,
    splits: Sequence[str] = SPLITS,
    tasks: Sequence[int] | None = None,
    catalogue: str | Path | Catalogue | None = None,
    reference: str | Path | None = None,
) -> pd.DataFrame:
    """Strata composition of the image lists in ``lists`` (``cocotasks sample check``).

    One row per (split, task) list found: images listed, images the instances file(s) do not hold
    (``unknown``), and how many known images fall in each class of :data:`IMAGE_CLASSES`. With
    ``reference`` (another list directory, e.g. the released lists) ``in_reference`` counts the
    images the two lists share.
    """
    import pandas as pd

    cat = catalogue if isinstance(catalogue, Catalogue) else load_catalogue(catalogue)
    if isinstance(instances, ImagePool):
        pool = instances
    elif isinstance(instances, str | Path):
        pool = read_pool(instances)
    else:
        pool = merge_pools([read_pool(p) for p in instances])
    if not Path(lists).is_dir():
        raise input_error(lists, None, "list directory not found")
    wanted = cat.select(None if tasks is None else list(dict.fromkeys(tasks)))
    rows = []
    for split in splits:
        found = set(find_image_list_tasks(lists, split))
        for task in (t for t in wanted if t.number in found):
            ids = np.asarray(read_image_list(image_list_path(lists, task.number, split)), dtype=np.int64)
            rows.append(_composition_row(pool, task, split, ids, reference))
    listed = {row["task"] for row in rows}
    absent = [t.number for t in wanted if t.number not in listed]
    if not rows or (tasks is not None and absent):
        names = f"imgIds_task_{{{','.join(map(str, absent))}}}_{{{','.join(splits)}}}.txt"
        raise input_error(lists, None, f"no image lists {names} found")
    return pd.DataFrame(rows)


def _composition_row(pool: ImagePool, task: Task, split: str, ids: np.ndarray, reference: str | Path | None) -> dict:
    where = pool.index_of(ids)
    known = where[where >= 0]
    counts = np.bincount(classify_images(pool, task.useful_category_ids)[known], minlength=len(IMAGE_CLASSES))
    row = {"split": split, "task": task.number, "name": task.name, "listed": int(ids.size),
           "unknown": int((where < 0).sum())}
    row.update({name: int(c) for name, c in zip(IMAGE_CLASSES, counts, strict=True)})
    if reference is not None:
        ref_path = image_list_path(reference, task.number, split)
        ref = read_image_list(ref_path) if ref_path.exists() else []
        row["in_reference"] = int(np.isin(ids, np.asarray(ref, dtype=np.int64)).sum())
    return row


def union_of_lists(lists: str | Path, split: str, tasks: Sequence[int] | None = None) -> dict:
    """Distinct images over the ``split`` lists in ``lists`` and the most lists one image is in."""
    numbers = find_image_list_tasks(lists, split) if tasks is None else list(dict.fromkeys(tasks))
    found = [t for t in numbers if image_list_path(lists, t, split).exists()]
    ids = [np.asarray(read_image_list(image_list_path(lists, t, split)), dtype=np.int64) for t in found]
    _, counts = np.unique(np.concatenate(ids) if ids else np.zeros(0, dtype=np.int64), return_counts=True)
    return {"split": split, "lists": len(found), "images": int(counts.size),
            "max_lists_per_image": int(counts.max()) if counts.size else 0}
