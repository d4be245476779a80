"""Check a downloaded COCO-Tasks release against the manifest shipped with the toolkit.

The manifest (``cocotasks/data/release_manifest.json``) lists each file of the authors'
``coco-tasks/dataset`` repository that the toolkit reads: its name, kind (``task`` file or
``detections``), size and sha256 as the Git LFS pointers give them (``null`` where not known). Each
file present is compared by size and hash and read through the toolkit's own reader: task files with
the task-file check, detections as the authors' loader reads them (a COCO results list, class ids
1..90, score > 0.02, the 128 best per image).
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from cocotasks.io.errors import CocoTasksError, input_error
from cocotasks.io.jsonio import load_json
from cocotasks.io.task_files import read_task_columns
from cocotasks.split import DETECTION_MIN_SCORE, DETECTIONS_PER_IMAGE, DetectionFile, select_detections

KINDS = ("task", "detections")
LFS_POINTER_START = b"version https://git-lfs.github.com/spec/"


@dataclass(frozen=True)
class ManifestEntry:
    """One released file: its path in the release, its kind, and its size and sha256 (None: not known)."""

    name: str
    kind: str
    size: int | None
    sha256: str | None


@dataclass(frozen=True)
class FileCheck:
    """One file's outcome (``ok``, ``missing``, ``truncated``, ``different``, ``unreadable``) and what was seen."""

    name: str
    status: str
    detail: str

    @property
    def ok(self) -> bool:
        """Whether the file is there, as released (or of unknown size and hash) and readable."""
        return self.status == "ok"


def default_manifest() -> Path:
    """The manifest shipped in the package."""
    return Path(str(resources.files("cocotasks") / "data" / "release_manifest.json"))


def read_manifest(path: str | Path | None = None) -> list[ManifestEntry]:
    """The entries of a manifest file (default: the shipped one), each checked."""
    path = Path(path) if path is not None else default_manifest()
    doc = load_json(path)
    files = doc.get("files") if isinstance(doc, dict) else None
    if not isinstance(files, list) or not files:
        raise input_error(path, "files", "expected a non-empty list of released files")
    entries = []
    for i, f in enumerate(files):
        if not isinstance(f, dict) or not isinstance(f.get("name"), str) or f.get("kind") not in KINDS:
            raise input_error(path, f"files[{i}]", f"expected name and kind ({', '.join(KINDS)})")
        size, sha = f.get("size"), f.get("sha256")
        if not (size is None or isinstance(size, int)) or not (sha is None or isinstance(sha, str) and len(sha) == 64):
            raise input_error(path, f"files[{i}]", "size must be an integer and sha256 64 hex digits, or null")
        entries.append(ManifestEntry(f["name"], f["kind"], size, sha))
    return entries


def read_released(path: Path, kind: str, data: bytes) -> str:
    """Read one released file (``data``, its bytes) through the toolkit's reader; a one-line summary of what it
    holds."""
    if kind == "task":
        columns = read_task_columns(path, data=data)
        return (f"{columns.image_ids.size} images, {columns.ann_id.size} objects, "
                f"{int(columns.label.sum())} preferred")
    file = DetectionFile.read(path, data)
    image_ids = np.unique(file.frame["image_id"].to_numpy())
    kept = select_detections(file, image_ids)
    return (f"{len(file.frame)} detections on {len(image_ids)} images; {len(kept)} kept as the authors' loader "
            f"keeps them (score > {DETECTION_MIN_SCORE}, the {DETECTIONS_PER_IMAGE} best per image)")


def check_file(root: str | Path, entry: ManifestEntry) -> FileCheck:
    """Compare one released file with its manifest entry and read it."""
    path = Path(root) / entry.name
    if not path.is_file():
        return FileCheck(entry.name, "missing", f"not found in {root}")
    data = path.read_bytes()  # read once: the pointer check, the hash and the reader all take these bytes
    size = len(data)
    if data.startswith(LFS_POINTER_START):
        return FileCheck(entry.name, "truncated", f"a Git LFS pointer of {size} bytes, not the file: run "
                                                  "`git lfs pull` in the release")
    if entry.size is not None and size < entry.size:
        return FileCheck(entry.name, "truncated", f"{size:,} of {entry.size:,} bytes")
    unknown = [what for what, value in (("size", entry.size), ("hash", entry.sha256)) if value is None]
    sha = hashlib.sha256(data).hexdigest() if entry.sha256 is not None else None
    try:
        summary = read_released(path, entry.kind, data)
    except CocoTasksError as exc:
        return FileCheck(entry.name, "unreadable", str(exc))
    if sha is not None and sha != entry.sha256:
        return FileCheck(entry.name, "different", f"sha256 {sha[:12]}… not the released {entry.sha256[:12]}… "
                                                  f"({size:,} bytes; reads as {summary})")
    if entry.size is not None and size != entry.size:
        return FileCheck(entry.name, "different", f"{size:,} bytes, not the released {entry.size:,} ({summary})")
    note = f"; {'/'.join(unknown)} not known" if unknown else ""
    return FileCheck(entry.name, "ok", summary + note)


def check_release(root: str | Path, entries: list[ManifestEntry]) -> Iterator[FileCheck]:
    """Check every manifest entry against the release folder ``root``, in manifest order."""
    if not Path(root).is_dir():
        raise input_error(root, None, "release folder not found")
    for entry in entries:
        yield check_file(root, entry)
