"""Generate the synthetic demo world: COCO images and instances, task files, raw votes, detections."""

from __future__ import annotations

import functools
import os
import shutil
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from cocotasks.categories import coco_categories
from cocotasks.demo.preferences import PREFERENCES, Instance, candidate_classes
from cocotasks.demo.scenes import DrawnObject, render_scene, sample_scene
from cocotasks.demo.simulated_annotators import Annotator, make_panel
from cocotasks.demo.simulated_detector import detect_image
from cocotasks.demo.world_panel import vote_on_image
from cocotasks.io.atomic import write_json_atomic
from cocotasks.io.errors import CocoTasksError
from cocotasks.io.image_lists import image_list_path, write_image_list
from cocotasks.io.task_files import build_task_data, task_file_path, write_task_file
from cocotasks.io.votes import Votes, write_votes
from cocotasks.vote_table import VoteTable, consistency
from cocotasks.worker_pool import forked_map

DEFAULT_IMAGES = 1500
SMALL_IMAGES = 48
TEST_EVERY = 4  # every 4th image goes to the test (val) split
IN_TASK_WITH_CANDIDATE = 0.85
IN_TASK_OTHERWISE = 0.08
MIN_IMAGES_PER_TASK_SPLIT = 3
JPEG_QUALITY = 90
WORLD_ENTRIES = ("images", "annotations", "image_lists", "instances_train.json", "instances_val.json",
                 "votes_train.json", "votes_test.json", "detections_test.json", "world.json")
SPLIT_OF_INSTANCES = {"train": "instances_train.json", "test": "instances_val.json"}


@dataclass
class WorldImage:
    """One generated image: its COCO record, split, JPEG bytes and annotations (with ids)."""

    record: dict
    split: str
    jpeg: bytes
    annotations: list[dict]
    instances: dict[int, Instance]
    visible: dict[int, float]


def _image_id(index: int) -> int:
    return 1000 + 3 * index


def _generate_image(seed: int, index: int) -> WorldImage:
    """Image ``index`` of the world of ``seed``, its annotation ids counted from 0 (see :func:`_numbered`)."""
    rng = np.random.default_rng([seed, 1, index])
    rendered = render_scene(rng, sample_scene(rng))
    while not rendered.objects:  # every image has at least one object (the paper drops empty ones)
        rendered = render_scene(rng, sample_scene(rng))
    image_id = _image_id(index)
    split = "test" if index % TEST_EVERY == TEST_EVERY - 1 else "train"
    h, w = rendered.image.shape[:2]
    record = {"id": image_id, "width": int(w), "height": int(h), "file_name": f"{image_id:012d}.jpg"}
    annotations, instances, visible = [], {}, {}
    for ann_id, obj in enumerate(rendered.objects):
        annotations.append(_annotation(obj, ann_id, image_id))
        if obj.instance is not None:
            instances[ann_id] = obj.instance
        visible[ann_id] = obj.visible_fraction
    ok, data = cv2.imencode(".jpg", rendered.image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise CocoTasksError(f"could not encode image {record['file_name']}")
    return WorldImage(record, split, data.tobytes(), annotations, instances, visible)


def _numbered(img: WorldImage, first: int) -> WorldImage:
    """``img`` with its annotation ids counted from ``first``."""
    return replace(img, annotations=[{**a, "id": first + a["id"]} for a in img.annotations],
                   instances={first + k: v for k, v in img.instances.items()},
                   visible={first + k: v for k, v in img.visible.items()})


def _annotation(obj: DrawnObject, ann_id: int, image_id: int) -> dict:
    return {"segmentation": obj.segmentation, "area": obj.area, "iscrowd": obj.iscrowd, "image_id": image_id,
            "bbox": obj.bbox, "category_id": obj.category_id, "id": ann_id}


def _assign_tasks(seed: int, world: list[WorldImage], tasks: list[int]) -> dict[tuple[int, str], list[int]]:
    """Task image lists: images with a usable class for the task, most of the time, plus a few others."""
    lists: dict[tuple[int, str], list[int]] = {(t, s): [] for t in tasks for s in ("train", "test")}
    candidates: dict[int, dict[int, int]] = {t: {} for t in tasks}
    for index, img in enumerate(world):
        rng = np.random.default_rng([seed, 2, index])
        draws = rng.random(len(tasks))
        names = [inst.category for inst in img.instances.values()]
        for t, draw in zip(tasks, draws, strict=True):
            useful = sum(n in candidate_classes(t) for n in names)
            candidates[t][img.record["id"]] = useful
            if draw < (IN_TASK_WITH_CANDIDATE if useful else IN_TASK_OTHERWISE):
                lists[(t, img.split)].append(img.record["id"])
    for (t, split), ids in lists.items():
        if len(ids) < MIN_IMAGES_PER_TASK_SPLIT:
            pool = sorted((-candidates[t][i.record["id"]], i.record["id"]) for i in world if i.split == split)
            for _, image_id in pool:
                if len(ids) >= MIN_IMAGES_PER_TASK_SPLIT:
                    break
                if image_id not in ids:
                    ids.append(image_id)
            ids.sort()
    return lists


def _vote(seed: int, world: dict[int, WorldImage], lists: dict[tuple[int, str], list[int]],
          panel: list[Annotator]) -> dict[str, Votes]:
    votes: dict[str, Votes] = {"train": {}, "test": {}}
    for (task, split), ids in lists.items():
        for image_id in ids:
            img = world[image_id]
            ann_ids = [a["id"] for a in img.annotations if not a["iscrowd"]]
            votes[split].setdefault(task, {})[image_id] = vote_on_image(
                seed, panel, task, image_id, ann_ids, [img.instances[a] for a in ann_ids])
    return votes


def _check_arguments(out_dir: Path, images: int, seed: int, annotators: int, unreliable: int) -> None:
    if seed < 0:
        raise CocoTasksError(f"--seed: must be a non-negative integer, got {seed}")
    if images < TEST_EVERY:
        raise CocoTasksError(f"--images: must be at least {TEST_EVERY} (one image in {TEST_EVERY} is a test image), "
                             f"got {images}")
    if annotators < 1:
        raise CocoTasksError(f"--annotators: must be at least 1, got {annotators}")
    if unreliable < 0:
        raise CocoTasksError(f"--unreliable: must be 0 or more, got {unreliable}")
    if out_dir.exists() and not out_dir.is_dir():
        raise CocoTasksError(f"{out_dir}: exists and is not a folder")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not (out_dir / "world.json").is_file():
        raise CocoTasksError(f"{out_dir}: folder is not empty and holds no demo world; choose an empty folder")


def generate_world(out_dir: str | Path, images: int | None = None, seed: int = 0, small: bool = False,
                   annotators: int = 5, progress: bool = True, unreliable: int = 0) -> Path:
    """Write a demo world to ``out_dir`` and return that path.

    ``images`` defaults to 1,500 (48 with ``small``). ``annotators`` careful annotators vote on every
    item, and ``unreliable`` more (a random clicker, a contrarian, in turns; see
    :func:`~cocotasks.demo.simulated_annotators.make_panel`). The same arguments always give the same files.
    Everything is written to a temporary folder first; a previous demo world in ``out_dir`` is replaced,
    other files there are left alone.
    """
    out_dir = Path(out_dir)
    count = images if images is not None else (SMALL_IMAGES if small else DEFAULT_IMAGES)
    _check_arguments(out_dir, count, seed, annotators, unreliable)
    tasks = sorted(PREFERENCES)
    world: list[WorldImage] = []
    next_ann_id = 500_000
    with tqdm(total=count, desc="demo world", unit="image", disable=not progress) as bar:
        # every image draws from its own generator: one worker per core, numbered in order afterwards
        for img in forked_map(functools.partial(_generate_image, seed), range(count), bar=bar):
            world.append(_numbered(img, next_ann_id))
            next_ann_id += len(img.annotations)
    by_id = {img.record["id"]: img for img in world}
    lists = _assign_tasks(seed, world, tasks)
    panel = make_panel(np.random.default_rng([seed, 4]), annotators, unreliable)
    votes = _vote(seed, by_id, lists, panel)
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
        try:
            _write(tmp, world, by_id, lists, votes, panel, seed, count)
            _publish(tmp, out_dir)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    except OSError as exc:
        raise CocoTasksError(f"{out_dir}: cannot write the demo world ({exc.strerror or exc})") from None
    return out_dir


def _write(tmp: Path, world: list[WorldImage], by_id: dict[int, WorldImage],
           lists: dict[tuple[int, str], list[int]], votes: dict[str, Votes], panel: list[Annotator],
           seed: int, count: int) -> None:
    (tmp / "images").mkdir()
    for img in world:
        (tmp / "images" / img.record["file_name"]).write_bytes(img.jpeg)
    info = {"description": "COCO-Tasks demo world (synthetic)", "version": "1", "seed": seed}
    for split, name in SPLIT_OF_INSTANCES.items():
        part = [img for img in world if img.split == split]
        write_json_atomic(tmp / name, {
            "info": info, "licenses": [], "images": [img.record for img in part],
            "annotations": [a for img in part for a in img.annotations],
            "categories": [dict(c) for c in coco_categories()],
        })
    summary = {}
    tables = {split: {task: part for task, _, part in VoteTable.from_votes(votes[split]).by_task()}
              for split in ("train", "test")}
    for (task, split), ids in lists.items():
        write_image_list(image_list_path(tmp / "image_lists", task, split), ids)
        table = tables[split].get(task)
        labels = dict(zip(table.keys[:, 2].tolist(), table.majority().tolist(), strict=True)) if table else {}
        agreement = consistency(*table.counts()) if table else float("nan")
        data = build_task_data([by_id[i].record for i in ids], [a for i in ids for a in by_id[i].annotations],
                               labels, {**info, "task": task, "split": split})
        write_task_file(task_file_path(tmp / "annotations", task, split), data)
        summary[f"{task}_{split}"] = {"task": task, "split": split, "images": len(ids),
                                      "objects": len(data["annotations"]), "preferred": sum(labels.values()),
                                      "agreement": None if np.isnan(agreement) else agreement}
    for split in ("train", "test"):
        write_votes(tmp / f"votes_{split}.json", votes[split])
    detections = []
    for img in world:
        if img.split == "test":
            rng = np.random.default_rng([seed, 5, img.record["id"]])
            detections += detect_image(rng, img.record, img.annotations, img.visible)
    write_json_atomic(tmp / "detections_test.json", detections)
    write_json_atomic(tmp / "world.json", {
        "format": "cocotasks-demo-world/1", "synthetic": True, "seed": seed, "images": count,
        "splits": {s: sum(img.split == s for img in world) for s in ("train", "test")},
        "annotators": {a.name: a.error_rate for a in panel},
        "unreliable": {a.name: a.kind for a in panel if a.kind != "careful"},
        "tasks": list(summary.values()),
        "attributes": {str(ann): {"category": inst.category, "size": inst.size, "material": inst.material,
                                  "state": inst.state}
                       for img in world for ann, inst in img.instances.items()},
    }, indent=True)


def _publish(tmp: Path, out_dir: Path) -> None:
    """Move the finished world into ``out_dir``, replacing the entries of a previous world."""
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in WORLD_ENTRIES:
        target = out_dir / name
        if target.is_dir():
            shutil.rmtree(target)
        elif target.exists():
            target.unlink()
        os.replace(tmp / name, target)
