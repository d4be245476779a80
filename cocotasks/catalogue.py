"""The task catalogue: the 14 tasks with names, prompts and useful COCO supercategories."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from cocotasks.categories import coco_categories, supercategories
from cocotasks.io.errors import input_error
from cocotasks.io.jsonio import load_json, require_keys

CATALOGUE_FORMAT = "cocotasks-catalogue/1"


@dataclass(frozen=True)
class Task:
    """One task: its number (1..14), short name, annotator prompt and useful supercategories."""

    number: int
    name: str
    prompt: str
    supercategories: tuple[str, ...]

    @functools.cached_property
    def useful_category_ids(self) -> frozenset[int]:
        """COCO class ids whose supercategory is useful for this task."""
        return frozenset(c["id"] for c in coco_categories() if c["supercategory"] in self.supercategories)


@dataclass(frozen=True)
class Catalogue:
    """An ordered set of tasks, looked up by number."""

    tasks: tuple[Task, ...]
    source: str = "built-in"
    share_threshold: float | None = None
    _by_number: dict[int, Task] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        self._by_number.update({t.number: t for t in self.tasks})

    @property
    def numbers(self) -> list[int]:
        """Task numbers in catalogue order."""
        return [t.number for t in self.tasks]

    def __getitem__(self, number: int) -> Task:
        return self._by_number[number]

    def __iter__(self):
        return iter(self.tasks)

    def __len__(self) -> int:
        return len(self.tasks)

    def select(self, numbers: list[int] | None) -> list[Task]:
        """Tasks for the given numbers (all when None); an unknown number is an error."""
        if numbers is None:
            return list(self.tasks)
        unknown = [n for n in numbers if n not in self._by_number]
        if unknown:
            raise input_error(self.source, "tasks", f"unknown task number(s) {unknown}; known: {self.numbers}")
        return [self._by_number[n] for n in numbers]

    def to_json(self) -> dict:
        """The catalogue in its file format."""
        return {
            "format": CATALOGUE_FORMAT,
            "supercategory_share_threshold": self.share_threshold,
            "tasks": [
                {"number": t.number, "name": t.name, "prompt": t.prompt, "supercategories": list(t.supercategories)}
                for t in self.tasks
            ],
        }


def parse_catalogue(data: dict, source: str) -> Catalogue:
    """Validate a catalogue document and build a :class:`Catalogue`."""
    if not isinstance(data, dict) or not isinstance(data.get("tasks"), list) or not data["tasks"]:
        raise input_error(source, "tasks", "missing or empty list of tasks")
    known = set(supercategories())
    tasks, seen = [], set()
    for i, t in enumerate(data["tasks"]):
        where = f"tasks[{i}]"
        require_keys(source, where, t, ("number", "name", "prompt", "supercategories"))
        if not isinstance(t["number"], int) or t["number"] < 1:
            raise input_error(source, f"{where}.number", f"expected a positive integer, got {t['number']!r}")
        if t["number"] in seen:
            raise input_error(source, f"{where}.number", f"duplicate task number {t['number']}")
        bad = [s for s in t["supercategories"] if s not in known]
        if bad:
            raise input_error(source, f"{where}.supercategories", f"unknown COCO supercategories {bad}")
        seen.add(t["number"])
        tasks.append(Task(t["number"], str(t["name"]), str(t["prompt"]), tuple(t["supercategories"])))
    return Catalogue(tuple(tasks), source=source, share_threshold=data.get("supercategory_share_threshold"))


@functools.cache
def _builtin() -> Catalogue:
    text = resources.files("cocotasks").joinpath("data/tasks.json").read_bytes()
    import orjson

    return parse_catalogue(orjson.loads(text), "built-in catalogue")


def load_catalogue(path: str | Path | None = None) -> Catalogue:
    """Load a catalogue file, or the built-in one when ``path`` is None."""
    if path is None:
        return _builtin()
    return parse_catalogue(load_json(path), str(path))
