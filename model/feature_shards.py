"""``cocotasks features`` past one process: each rank fills a part file for its share of the images,
then rank 0 merges the parts into the one feature file a single process would have written.

Rank r of w takes images r, r + w, r + 2w, … (in image-id order) and writes
``OUT.part{r}-of-{w}``, an ordinary resumable feature file of those images; an interrupted job
restarted with the same ranks finishes the parts. After a barrier rank 0 checks every part's tag and
ids, copies their vectors into ``OUT`` (atomically) and removes the parts.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pandas as pd

from cocotasks.io.atomic import atomic_path
from cocotasks.io.errors import input_error
from cocotasks.io.feature_file import FeatureTag
from cocotasks.model.features import ID_COLUMNS, Work, create_file, fill, open_existing, prepare

MERGE_ROWS = 16_384  # vectors copied per read, to bound memory on large files


def part_path(out: Path, rank: int, world_size: int) -> Path:
    """The part file of ``rank``."""
    return out.with_name(f"{out.name}.part{rank}-of-{world_size}")


def shard_work(work: Work, rank: int, world_size: int) -> Work:
    """Images ``rank``, ``rank + world_size``, … of ``work`` with their objects and detections."""
    keep = np.arange(len(work.image_ids)) % world_size == rank
    image_ids = work.image_ids[keep]

    def rows(frame: pd.DataFrame) -> pd.DataFrame:
        return frame[frame["image_id"].isin(image_ids)].reset_index(drop=True)

    return Work(image_ids, tuple(p for p, k in zip(work.paths, keep, strict=True) if k), rows(work.objects),
                None if work.detections is None else rows(work.detections))


def _copy_part(handle: h5py.File, part: Path, tag: FeatureTag, work: Work) -> np.ndarray:
    """Copy one part's vectors into the open merged file; returns the indices of its images in ``work``."""
    with h5py.File(part, "r") as source:
        if FeatureTag.from_attrs(source.attrs, part) != tag:
            raise input_error(part, "attrs", f"was made with other settings than {tag.describe()}; remove the parts")
        if not source["progress/done"][...].all():
            raise input_error(part, "progress/done", "incomplete part; rerun the same job to finish it")
        for group, frame in work.groups().items():
            if group not in source:
                continue
            rows = pd.Index(frame[ID_COLUMNS[group]]).get_indexer(source[f"{group}/ids"][...])
            if (rows < 0).any() or (np.diff(rows) <= 0).any():
                raise input_error(part, f"{group}/ids", "ids differ from this job's; remove the part files")
            for start in range(0, len(rows), MERGE_ROWS):
                stop = start + MERGE_ROWS
                handle[f"{group}/features"][rows[start:stop]] = source[f"{group}/features"][start:stop]
        return np.searchsorted(work.image_ids, source["progress/image_ids"][...])


def merge_parts(out: Path, tag: FeatureTag, work: Work, parts: list[Path]) -> None:
    """Write ``out`` from the complete part files ``parts`` (together all of ``work``'s images)."""
    missing = [p for p in parts if not p.is_file()]
    if missing:
        raise input_error(missing[0], None, "part file not found; rerun the whole job")
    with atomic_path(out) as tmp:
        create_file(tmp, tag, work)
        with h5py.File(tmp, "r+") as handle:
            done = np.zeros(len(work.image_ids), dtype=np.uint8)
            for part in parts:
                done[_copy_part(handle, part, tag, work)] = 1
            if not done.all():
                raise input_error(parts[0], "progress/image_ids", f"the parts lack {int((done == 0).sum())} images")
            handle["progress/done"][...] = done
    for part in parts:
        part.unlink()


def extract_features_sharded(annotations_dir: str | Path, images_dir: str | Path, weights: str,
                             out: str | Path, rank: int, world_size: int, barrier: Callable[[], None],
                             device: str = "cpu", detections: str | Path | None = None, crop_size: int = 224,
                             batch_size: int = 64, workers: int = 2, pretrained: bool = True,
                             progress: bool = True) -> int:
    """This rank's share of :func:`~cocotasks.model.features.extract_features`; rank 0 merges after ``barrier()``.

    Returns the number of images this rank computed. A complete ``out`` is left as it is; an
    incomplete one (from a single-process run) must be finished by a single process.
    """
    out = Path(out)
    work, backbone, tag = prepare(annotations_dir, images_dir, weights, detections, crop_size, pretrained,
                                  device)
    if out.exists():
        if open_existing(out, tag, work).all():
            return 0
        raise input_error(out, "progress", "incomplete file of a single-process run; finish it without "
                          "torchrun, or remove it")
    computed = fill(part_path(out, rank, world_size), tag, shard_work(work, rank, world_size), backbone, device,
                    batch_size, workers, progress and rank == 0)
    barrier()
    if rank == 0:
        merge_parts(out, tag, work, [part_path(out, r, world_size) for r in range(world_size)])
    return computed
