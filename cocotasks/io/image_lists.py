"""Image lists: ``imgIds_task_{t}_{split}.txt``, one COCO image id per line."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from cocotasks.io.atomic import write_text_atomic
from cocotasks.io.errors import input_error

SPLITS = ("train", "test")


def image_list_path(directory: str | Path, task: int, split: str) -> Path:
    """Path of the image list of ``task`` and ``split`` in ``directory``."""
    return Path(directory) / f"imgIds_task_{task}_{split}.txt"


def read_image_list(path: str | Path) -> list[int]:
    """Read image ids, one per line (blank lines ignored); a non-integer or duplicate is an error."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except FileNotFoundError:
        raise input_error(path, None, "file not found") from None
    ids: list[int] = []
    seen: set[int] = set()
    for number, line in enumerate(lines, start=1):
        text = line.strip()
        if not text:
            continue
        try:
            image_id = int(text)
        except ValueError:
            raise input_error(path, f"line {number}", f"not an image id: {text!r}") from None
        if image_id in seen:
            raise input_error(path, f"line {number}", f"duplicate image id {image_id}")
        seen.add(image_id)
        ids.append(image_id)
    return ids


def write_image_list(path: str | Path, image_ids: Iterable[int]) -> None:
    """Write image ids one per line, atomically."""
    write_text_atomic(path, "".join(f"{int(i)}\n" for i in image_ids))


def read_image_lists(directory: str | Path, split: str, tasks: Iterable[int]) -> dict[int, list[int]]:
    """Read the image lists of several tasks of one split from ``directory``."""
    return {t: read_image_list(image_list_path(directory, t, split)) for t in tasks}


def find_image_list_tasks(directory: str | Path, split: str) -> list[int]:
    """Task numbers that have an image list of ``split`` in ``directory``, sorted."""
    found = []
    for p in Path(directory).glob(f"imgIds_task_*_{split}.txt"):
        middle = p.name[len("imgIds_task_") : -len(f"_{split}.txt")]
        if middle.isdigit():
            found.append(int(middle))
    return sorted(found)
