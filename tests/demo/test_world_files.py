"""The generated world's files: validity, masks against boxes, votes against the export, detections."""

from __future__ import annotations

import contextlib
import hashlib
import io
from pathlib import Path

import cv2
import numpy as np
import orjson
import pytest
from pycocotools.coco import COCO

from cocotasks.categories import category_id_by_name
from cocotasks.cli import main
from cocotasks.demo.preferences import Instance, preferred
from cocotasks.demo.scenes import _polygon_geometry, _polygons
from cocotasks.demo.world import generate_world
from cocotasks.io.detections import read_detections
from cocotasks.io.image_lists import read_image_list
from cocotasks.io.instances import load_instances
from cocotasks.io.task_files import find_task_files, read_task_file
from cocotasks.io.votes import read_votes

SPLIT_FILE = {"train": "instances_train.json", "test": "instances_val.json"}


def _coco(path: Path) -> COCO:
    with contextlib.redirect_stdout(io.StringIO()):
        return COCO(str(path))


def _digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_same_seed_same_bytes_other_seed_other_world(small_world: Path, tmp_path: Path) -> None:
    again = generate_world(tmp_path / "again", seed=0, small=True, progress=False)
    assert _digest(again) == _digest(small_world)
    other = generate_world(tmp_path / "other", seed=1, small=True, progress=False)
    assert (other / "instances_train.json").read_bytes() != (small_world / "instances_train.json").read_bytes()


def test_every_file_present(small_world: Path) -> None:
    for name in ("instances_train.json", "instances_val.json", "votes_train.json", "votes_test.json",
                 "detections_test.json", "world.json"):
        assert (small_world / name).is_file(), name
    found = find_task_files(small_world / "annotations")
    assert sorted(found) == sorted((t, s) for t in range(1, 15) for s in ("train", "test"))
    for t in range(1, 15):
        for split in ("train", "test"):
            assert (small_world / "image_lists" / f"imgIds_task_{t}_{split}.txt").is_file()


def test_instances_load_with_unique_ids_and_real_classes(small_world: Path) -> None:
    image_ids, ann_ids = set(), set()
    for name in SPLIT_FILE.values():
        coco = _coco(small_world / name)
        assert not image_ids & set(coco.imgs)
        assert not ann_ids & set(coco.anns)
        image_ids |= set(coco.imgs)
        ann_ids |= set(coco.anns)
        assert {c["name"]: c["id"] for c in coco.dataset["categories"]} == category_id_by_name()
        for img in coco.imgs.values():
            pixels = cv2.imread(str(small_world / "images" / img["file_name"]))
            assert pixels.shape == (img["height"], img["width"], 3)
            assert 1 <= len(coco.imgToAnns[img["id"]]) <= 13  # 1-12 objects, perhaps one crowd region
    assert len(image_ids) == 48


def test_masks_match_boxes_and_areas(small_world: Path) -> None:
    crowds = 0
    for name in SPLIT_FILE.values():
        coco = _coco(small_world / name)
        for ann in coco.anns.values():
            mask = coco.annToMask(ann)
            ys, xs = np.nonzero(mask)
            box = [xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1]
            assert np.abs(np.array(box) - np.array(ann["bbox"])).max() <= 1, ann["id"]
            assert abs(int(mask.sum()) - ann["area"]) <= 1
            crowds += ann["iscrowd"]
            if ann["iscrowd"]:
                assert isinstance(ann["segmentation"], dict) and "counts" in ann["segmentation"]
            else:
                assert isinstance(ann["segmentation"], list) and all(len(p) >= 6 for p in ann["segmentation"])
                points = np.concatenate([np.reshape(p, (-1, 2)) for p in ann["segmentation"]])
                x, y, w, h = ann["bbox"]
                past = [x - points[:, 0].min(), y - points[:, 1].min(),
                        points[:, 0].max() - (x + w), points[:, 1].max() - (y + h)]
                assert max(past) <= 1, (ann["id"], past)  # no polygon reaches more than 1 px past its box
    assert crowds >= 1


def test_traced_line_is_pulled_onto_the_mask_box() -> None:
    # a 4x3 block with a 1-pixel line running 5 pixels to the right of its middle row; the outline runs
    # through pixel centres (2.5 .. 10.5) and pycocotools rasterises 3x2 of the block plus 1 pixel of the
    # line (x 3..7, y 3..5); the line's tip moves from 10.5 to the box edge plus half a pixel
    visible = np.zeros((8, 16), dtype=bool)
    visible[2:5, 2:6] = True
    visible[3, 6:11] = True
    polys, area, box = _polygon_geometry(_polygons(visible), 8, 16)
    assert box == [3.0, 3.0, 4.0, 2.0] and area == 7.0
    assert polys == [[2.5, 2.5, 2.5, 4.5, 5.5, 4.5, 6.5, 3.5, 7.5, 3.5, 6.5, 3.5, 5.5, 2.5]]



def test_task_files_load_and_match_lists_and_instances(small_world: Path) -> None:
    for (task, split), path in find_task_files(small_world / "annotations").items():
        data = read_task_file(path)
        coco = _coco(path)
        instances = _coco(small_world / SPLIT_FILE[split])
        listed = read_image_list(small_world / "image_lists" / f"imgIds_task_{task}_{split}.txt")
        assert sorted(coco.imgs) == sorted(listed)
        assert len(listed) >= 3
        expected = {a["id"] for i in listed for a in instances.imgToAnns[i]}
        assert {a["id"] for a in data["annotations"]} == expected
        for ann in data["annotations"]:
            original = instances.anns[ann["id"]]
            assert ann["COCO_category_id"] == original["category_id"]
            assert ann["bbox"] == original["bbox"]


def test_distractors_and_crowds_never_preferred(small_world: Path) -> None:
    never = {category_id_by_name()[n] for n in ("person", "dog", "cat")}
    seen = 0
    for path in find_task_files(small_world / "annotations").values():
        for ann in read_task_file(path)["annotations"]:
            if ann["COCO_category_id"] in never or ann["iscrowd"]:
                seen += 1
                assert ann["category_id"] == 0
    assert seen > 0


def _agreement(yes: int, n: int) -> float:
    return (yes * (yes - 1) + (n - yes) * (n - yes - 1)) / (n * (n - 1))


def test_export_is_the_majority_of_the_raw_votes(small_world: Path) -> None:
    summary = {(t["task"], t["split"]): t for t in orjson.loads((small_world / "world.json").read_bytes())["tasks"]}
    for split in ("train", "test"):
        votes = read_votes(small_world / f"votes_{split}.json")
        for task in range(1, 15):
            data = read_task_file(small_world / "annotations" / f"task_{task}_{split}.json")
            labels = {a["id"]: a["category_id"] for a in data["annotations"]}
            crowd = {a["id"] for a in data["annotations"] if a["iscrowd"]}
            assert set(votes[task]) == {img["id"] for img in data["images"]}
            agreements = []
            for image_votes in votes[task].values():
                assert len(image_votes) == 5
                objects = set.union(*(set(v) for v in image_votes.values()))
                assert not objects & crowd
                for ann in objects:
                    yes = sum(v[ann] for v in image_votes.values())
                    assert labels[ann] == int(yes >= 3)
                    agreements.append(_agreement(yes, 5))
            assert summary[(task, split)]["agreement"] == pytest.approx(np.mean(agreements))
            assert summary[(task, split)]["preferred"] == sum(labels.values())


def test_detections_are_valid_and_informative(small_world: Path) -> None:
    frame = read_detections(small_world / "detections_test.json")
    val = _coco(small_world / "instances_val.json")
    assert set(frame["image_id"]) <= set(val.imgs)
    assert set(frame["category_id"]) <= set(category_id_by_name().values())
    assert frame["score"].between(0.03, 1.0).all()
    widths = frame["image_id"].map(lambda i: val.imgs[i]["width"])
    heights = frame["image_id"].map(lambda i: val.imgs[i]["height"])
    assert (frame["x"] >= 0).all() and (frame["y"] >= 0).all()
    assert (frame["x"] + frame["w"] <= widths + 0.01).all() and (frame["y"] + frame["h"] <= heights + 0.01).all()
    results = val.loadRes(str(small_world / "detections_test.json"))
    assert len(results.anns) == len(frame)
    matched = []
    for r in frame.itertuples():
        gts = [a for a in val.imgToAnns[r.image_id] if a["category_id"] == r.category_id and not a["iscrowd"]]
        ious = [_iou((r.x, r.y, r.w, r.h), a["bbox"]) for a in gts]
        matched.append(max(ious, default=0.0) >= 0.5)
    matched = np.array(matched)
    assert matched.mean() > 0.5
    assert frame["score"][matched].mean() > frame["score"][~matched].mean() + 0.1


def _iou(a, b) -> float:
    ax1, ay1, bx1, by1 = a[0] + a[2], a[1] + a[3], b[0] + b[2], b[1] + b[3]
    w = max(0.0, min(ax1, bx1) - max(a[0], b[0]))
    h = max(0.0, min(ay1, by1) - max(a[1], b[1]))
    inter = w * h
    return inter / (a[2] * a[3] + b[2] * b[3] - inter)


def test_project_validator_accepts_the_world(small_world: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for name in SPLIT_FILE.values():
        assert load_instances(small_world / name)["images"]
    main(["validate", "--annotations", str(small_world / "annotations"), "--lists", str(small_world / "image_lists"),
          "--votes", str(small_world / "votes_test.json"), "--detections", str(small_world / "detections_test.json")])
    assert capsys.readouterr().out.count(" OK") == 3


def test_labels_follow_the_hidden_model_and_class_alone_does_not_decide(small_world: Path) -> None:
    summary = orjson.loads((small_world / "world.json").read_bytes())
    attributes = {int(k): Instance(**v) for k, v in summary["attributes"].items()}
    agree = total = 0
    mixed_classes = 0
    for (task, _), path in find_task_files(small_world / "annotations").items():
        data = read_task_file(path)
        by_image: dict[int, list[dict]] = {}
        for ann in data["annotations"]:
            if not ann["iscrowd"]:
                by_image.setdefault(ann["image_id"], []).append(ann)
        labels_of_class: dict[int, set[int]] = {}
        for anns in by_image.values():
            truth = preferred(task, [attributes[a["id"]] for a in anns])
            agree += sum(int(t) == a["category_id"] for t, a in zip(truth, anns, strict=True))
            total += len(anns)
            for a in anns:
                labels_of_class.setdefault(a["COCO_category_id"], set()).add(a["category_id"])
        mixed_classes += sum(labels == {0, 1} for labels in labels_of_class.values())
    assert agree / total > 0.95
    assert mixed_classes >= 14  # on average at least one class per task is chosen in one place, not in another
