"""``cocotasks check-release`` on small fabricated releases and manifests (real sizes only in the shipped one)."""

from __future__ import annotations

import hashlib
import json
from collections import Counter
from pathlib import Path

import orjson
import pytest

from cocotasks.cli import main
from cocotasks.io.task_files import write_task_file
from cocotasks.release_check import read_manifest

from .fixtures import image, obj, task_data

# the figures (the LFS pointers of coco-tasks/dataset)
FASTER_SHA256 = "12e1b0a4a0a9c73d32a71c67fa0850b131157d5049482075abe4de741d2ffa48"
TASK_1_TEST_SHA256 = "5ca0b89f6f1d016396cde8ad2bf2590838d4d5e6c8a0dadfd9f140e3fdbe9d3d"
DETECTIONS = [{"image_id": 1, "category_id": 62, "bbox": [10, 10, 20, 20], "score": 0.9},
              {"image_id": 1, "category_id": 62, "bbox": [50, 40, 20, 20], "score": 0.01},  # below 0.02
              {"image_id": 2, "category_id": 1, "bbox": [0, 0, 5, 5], "score": 0.5}]


def _entry(root: Path, name: str, kind: str, **override: object) -> dict:
    data = (root / name).read_bytes() if (root / name).exists() else b""
    return {"name": name, "kind": kind, "size": len(data), "sha256": hashlib.sha256(data).hexdigest(), **override}


def _release(tmp_path: Path) -> tuple[Path, Path]:
    """A release with one file per outcome, and its manifest."""
    root = tmp_path / "release"
    gt = task_data([obj(1, 1, 62, 10, 10, 20, 1), obj(2, 1, 62, 50, 40, 20, 0)], [image(1)])
    for name in ("ok", "different", "truncated", "unknown", "unreadable"):
        write_task_file(root / "annotations" / f"task_{name}.json", gt)
    (root / "detections_faster.json").write_bytes(orjson.dumps(DETECTIONS))
    (root / "annotations" / "task_lfs.json").write_text("version https://git-lfs.github.com/spec/v1\n"
                                                        "oid sha256:" + "0" * 64 + "\nsize 5817885\n")
    entries = [_entry(root, f"annotations/task_{n}.json", "task") for n in ("ok", "different", "truncated", "unknown")]
    entries[1]["sha256"] = "f" * 64
    entries[2]["size"] += 10
    entries[3].update(size=None, sha256=None)
    bad = gt | {"annotations": [gt["annotations"][0] | {"category_id": 2}]}
    (root / "annotations" / "task_unreadable.json").write_bytes(orjson.dumps(bad))
    entries += [_entry(root, "annotations/task_unreadable.json", "task"),
                _entry(root, "annotations/task_lfs.json", "task", size=5817885),
                _entry(root, "detections_faster.json", "detections"),
                _entry(root, "detections_yolo.json", "detections")]
    manifest = tmp_path / "manifest.json"
    manifest.write_text(json.dumps({"files": entries}))
    return root, manifest


def test_one_line_per_file_saying_what_is_wrong(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    root, manifest = _release(tmp_path)
    with pytest.raises(SystemExit) as stop:
        main(["check-release", str(root), "--manifest", str(manifest), "--no-progress"])
    assert stop.value.code == 2
    out, err = capsys.readouterr()
    lines = out.splitlines()
    assert len(lines) == 8
    assert lines[0] == "ok         annotations/task_ok.json: 1 images, 2 objects, 1 preferred"
    assert lines[1].startswith("different  annotations/task_different.json: sha256 ")
    assert "not the released ffffffffffff… (" in lines[1] and "reads as 1 images, 2 objects" in lines[1]
    size = (root / "annotations/task_truncated.json").stat().st_size
    assert lines[2] == f"truncated  annotations/task_truncated.json: {size:,} of {size + 10:,} bytes"
    assert lines[3] == "ok         annotations/task_unknown.json: 1 images, 2 objects, 1 preferred; size/hash not known"
    assert lines[4].startswith("unreadable annotations/task_unreadable.json: ")
    assert "annotations[0].category_id" in lines[4]
    assert lines[5].startswith("truncated  annotations/task_lfs.json: a Git LFS pointer of ")
    assert lines[6] == ("ok         detections_faster.json: 3 detections on 2 images; 2 kept as the authors' loader "
                        "keeps them (score > 0.02, the 128 best per image)")
    assert lines[7] == f"missing    detections_yolo.json: not found in {root}"
    assert err.splitlines()[-1] == (f"error: {root}: 5 of 8 released files are not as released "
                                    "(different, missing, truncated, unreadable)")


def test_a_complete_release_passes(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    root, _ = _release(tmp_path)
    manifest = tmp_path / "complete.json"
    manifest.write_text(json.dumps({"files": [_entry(root, "annotations/task_ok.json", "task"),
                                              _entry(root, "detections_faster.json", "detections")]}))
    main(["check-release", str(root), "--manifest", str(manifest), "--no-progress"])
    assert capsys.readouterr().out.splitlines()[-1] == f"{root}: all 2 released files ok"


def test_each_file_is_read_once(tmp_path: Path, capsys: pytest.CaptureFixture,
                                monkeypatch: pytest.MonkeyPatch) -> None:
    """One read a file gives the pointer check, the hash and the reader their bytes."""
    root, manifest = _release(tmp_path)
    opened: Counter[str] = Counter()
    real_open = Path.open

    def counted(self: Path, *args: object, **kwargs: object) -> object:
        if self.is_relative_to(root):
            opened[self.relative_to(root).as_posix()] += 1
        return real_open(self, *args, **kwargs)

    monkeypatch.setattr(Path, "open", counted)
    with pytest.raises(SystemExit):
        main(["check-release", str(root), "--manifest", str(manifest), "--no-progress"])
    assert capsys.readouterr().out.count("\n") == 8
    present = sorted(p.relative_to(root).as_posix() for p in root.rglob("*.json"))
    assert opened == dict.fromkeys(present, 1)


def test_the_shipped_manifest_holds_the_lfs_pointers_values() -> None:
    entries = {e.name: e for e in read_manifest()}
    assert sorted(entries) == sorted([f"annotations/task_{t}_{s}.json" for t in range(1, 15) for s in ("train", "test")]
                                     + ["detections_faster.json", "detections_yolo.json"])
    faster, task_1 = entries["detections_faster.json"], entries["annotations/task_1_test.json"]
    assert (faster.size, faster.sha256) == (159_359_368, FASTER_SHA256)
    assert (task_1.size, task_1.sha256) == (5_817_885, TASK_1_TEST_SHA256)
    assert all(e.size and e.sha256 for e in entries.values())


def test_a_bad_manifest_is_one_line(tmp_path: Path) -> None:
    from cocotasks.io.errors import CocoTasksError

    (tmp_path / "m.json").write_text(json.dumps({"files": [{"name": "a.json", "kind": "pictures"}]}))
    with pytest.raises(CocoTasksError, match=r"m\.json: files\[0\]: expected name and kind \(task, detections\)"):
        read_manifest(tmp_path / "m.json")
