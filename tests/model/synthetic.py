"""A small synthetic world for the model tests: task files, features, detections and JPEGs.

Task 1 prefers chairs when the image has one and tables otherwise (context); task 2 prefers bottles
whose feature says "clean" (appearance); task 3 prefers cups (class).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from cocotasks.io.atomic import write_json_atomic
from cocotasks.io.feature_file import FeatureTag, write_feature_file
from cocotasks.io.task_files import build_task_data, task_file_path, write_task_file

CLASSES = (62, 67, 44, 47, 1)  # chair, dining table, bottle, cup, person
TASKS = (1, 2, 3)
DIM = 16
TAG = FeatureTag("synthetic", "none", "0" * 64, 32, DIM)


def _features(rng: np.random.Generator, classes: np.ndarray, clean: np.ndarray) -> np.ndarray:
    out = rng.normal(0.0, 0.3, size=(len(classes), DIM)).astype(np.float32)
    out[np.arange(len(classes)), [CLASSES.index(c) for c in classes]] += 2.0
    out[:, 8] += np.where(clean, 1.5, -1.5)
    return out


def _labels(classes: np.ndarray, clean: np.ndarray) -> dict[int, np.ndarray]:
    has_chair = (classes == 62).any()
    return {1: (classes == (62 if has_chair else 67)), 2: (classes == 44) & clean, 3: classes == 47}


def make_world(root: Path, n_images: int = 60, seed: int = 0, images: bool = False,
               detections: bool = True) -> Path:
    """Write ``root/annotations``, ``root/features.h5`` (with whole-image vectors; + ``detections_test.json``,
    ``images/``)."""
    rng = np.random.default_rng(seed)
    per_split: dict[str, dict[int, tuple[list, list, dict]]] = {
        s: {t: ([], [], {}) for t in TASKS} for s in ("train", "test")}
    ids, image_ids, feats = [], [], []
    det_rows, det_feats = [], []
    ann_id = 1000
    if images:
        (root / "images").mkdir(parents=True, exist_ok=True)
    for k in range(n_images):
        image_id, split = 10 + k, "train" if k % 3 else "test"
        width, height = 64 + 8 * (k % 4), 48 + 8 * (k % 3)
        n = int(rng.integers(1, 7))
        classes = rng.choice(CLASSES, size=n)
        clean = rng.random(n) < 0.5
        labels = _labels(classes, clean)
        xy = rng.uniform(0, 0.5, size=(n, 2)) * [width, height]
        wh = rng.uniform(0.1, 0.5, size=(n, 2)) * [width, height]
        boxes = np.round(np.concatenate([xy, wh], axis=1), 1)
        image = {"id": image_id, "width": width, "height": height, "file_name": f"{image_id:012d}.jpg"}
        anns = []
        for j in range(n):
            x, y, w, h = (float(v) for v in boxes[j])
            anns.append({"id": ann_id + j, "image_id": image_id, "category_id": int(classes[j]),
                         "bbox": [x, y, w, h], "area": w * h, "iscrowd": 0,
                         "segmentation": [[x, y, x + w, y, x + w, y + h, x, y + h]]})
        ann_id += n
        f = _features(rng, classes, clean)
        ids.extend(a["id"] for a in anns)
        image_ids.extend([image_id] * n)
        feats.append(f)
        for t in TASKS:
            if rng.random() < 0.8:
                imgs, all_anns, lab = per_split[split][t]
                imgs.append(image)
                all_anns.extend(anns)
                lab.update({a["id"]: int(labels[t][j]) for j, a in enumerate(anns)})
        if split == "test":
            for j in range(n):
                jitter = boxes[j] + rng.normal(0, 1.0, 4) * [1, 1, 0, 0]
                det_rows.append({"image_id": image_id, "category_id": int(classes[j]),
                                 "bbox": [float(v) for v in np.clip(jitter, 0, None)],
                                 "score": float(rng.uniform(0.5, 1.0))})
                det_feats.append(f[j] + rng.normal(0, 0.1, DIM))
            det_rows.append({"image_id": image_id, "category_id": int(rng.choice(CLASSES)),
                             "bbox": [1.0, 1.0, 10.0, 10.0], "score": float(rng.uniform(0.0, 0.3))})
            det_feats.append(rng.normal(0, 1.0, DIM))
        if images:
            picture = np.full((height, width, 3), 40 + 10 * (k % 5), dtype=np.uint8)
            for x, y, w, h in boxes.astype(int):
                cv2.rectangle(picture, (x, y), (x + w, y + h), (200, 30 * (k % 7), 90), -1)
            cv2.imwrite(str(root / "images" / image["file_name"]), picture)
    annotations = root / "annotations"
    for split, by_task in per_split.items():
        for t, (imgs, all_anns, lab) in by_task.items():
            write_task_file(task_file_path(annotations, t, split), build_task_data(imgs, all_anns, lab))
    det_kw = {}
    if detections:
        write_json_atomic(root / "detections_test.json", det_rows)
        det_kw = {"detection_ids": np.arange(len(det_rows)),
                  "detection_image_ids": [d["image_id"] for d in det_rows],
                  "detection_boxes": [d["bbox"] for d in det_rows], "detection_features": np.array(det_feats)}
    whole = sorted(set(image_ids))  # whole-image vectors from their own generator: the other draws stay as they were
    image_kw = {"image_ids": np.array(whole), "image_features": np.random.default_rng(seed + 1).normal(
        0.0, 1.0, size=(len(whole), DIM))}
    write_feature_file(root / "features.h5", TAG, np.array(ids), np.array(image_ids), np.concatenate(feats),
                       **det_kw, **image_kw)
    return root
