"""How an output was made: ``provenance.json`` beside the outputs of benchmark, train, predict and evaluate.

One rule for every command: the output folder holds ``provenance.json`` with the command, the
toolkit version, the settings the results depend on, and each input's path, size and sha256 (a
folder input: the sha256 of its sorted ``name sha256`` lines over the files a command reads from
it). A command that resumes or adds to a folder compares its settings with the recorded ones and
refuses, naming every setting that differs, rather than mixing two runs' results.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from pathlib import Path

import orjson

from cocotasks import __version__
from cocotasks.io.atomic import write_json_atomic
from cocotasks.io.errors import CocoTasksError, input_error
from cocotasks.io.file_hash import file_sha256

PROVENANCE_FILE = "provenance.json"
PROVENANCE_FORMAT = "cocotasks-provenance/1"
FOLDER_PATTERNS = ("task_*_*.json", "coco_task_*.json", "imgIds_task_*.txt")  # what commands read from a folder


def describe_input(path: str | Path) -> dict:
    """Path, size and sha256 of a file; of a folder, its data files' count and one sha256 over them."""
    path = Path(path)
    if path.is_file():
        return {"path": str(path), "size": path.stat().st_size, "sha256": file_sha256(path)}
    if not path.is_dir():
        raise input_error(path, None, "not found")
    files = sorted({f for pattern in FOLDER_PATTERNS for f in path.glob(pattern) if f.is_file()})
    lines = "".join(f"{f.name} {file_sha256(f)}\n" for f in files)
    return {"path": str(path), "files": len(files), "sha256": hashlib.sha256(lines.encode()).hexdigest()}


def provenance(command: str, settings: Mapping[str, object], inputs: Mapping[str, str | Path | None]) -> dict:
    """The record of one output: ``settings`` (JSON values), the toolkit version and ``inputs`` described
    (inputs given as None are left out)."""
    return {"format": PROVENANCE_FORMAT, "command": command, "toolkit_version": __version__,
            "settings": orjson.loads(orjson.dumps(settings, default=str, option=orjson.OPT_SORT_KEYS)),
            "inputs": {name: describe_input(p) for name, p in inputs.items() if p is not None}}


def read_provenance(directory: str | Path) -> dict | None:
    """The record in ``directory``, None when it has none."""
    path = Path(directory) / PROVENANCE_FILE
    if not path.is_file():
        return None
    try:
        return orjson.loads(path.read_bytes())
    except orjson.JSONDecodeError:
        raise input_error(path, None, "not valid JSON") from None


def differing_settings(old: Mapping, new: Mapping, prefix: str = "") -> list[str]:
    """Dotted names of the settings whose values differ between two settings dicts (nested dicts key by key)."""
    names = []
    for key in sorted(set(old) | set(new), key=str):
        a, b = old.get(key), new.get(key)
        if isinstance(a, Mapping) and isinstance(b, Mapping):
            names += differing_settings(a, b, f"{prefix}{key}.")
        elif a != b:
            names.append(f"{prefix}{key}")
    return names


def describe_difference(old: Mapping, new: Mapping, names: list[str]) -> str:
    """``epochs 20 -> 5, rows ...``: the differing settings with their recorded and new values."""
    def value(settings: Mapping, name: str) -> object:
        for part in name.split("."):
            settings = settings.get(part) if isinstance(settings, Mapping) else None
        return settings

    return ", ".join(f"{n} {value(old, n)!r} -> {value(new, n)!r}" for n in names)


def refuse_other_settings(directory: str | Path, record: dict, ignored: tuple[str, ...] = ()) -> None:
    """Raise when ``directory`` holds a record of another command or other settings (``ignored`` settings
    aside), naming each setting that differs; a folder without a record passes."""
    old = read_provenance(directory)
    if old is None:
        return
    where = Path(directory) / PROVENANCE_FILE
    if old.get("command") != record["command"]:
        raise input_error(where, "command", f"this folder holds the output of `{old.get('command')}`; use another "
                                            "output folder")
    names = [n for n in differing_settings(old.get("settings", {}), record["settings"])
             if n.split(".")[0] not in ignored]
    if names:
        raise CocoTasksError(f"{where}: this folder holds a run with other settings "
                             f"({describe_difference(old['settings'], record['settings'], names)}); "
                             "use another output folder or the same settings")


def write_provenance(directory: str | Path, record: dict) -> Path:
    """Write ``record`` as ``directory/provenance.json`` (atomically)."""
    path = Path(directory) / PROVENANCE_FILE
    write_json_atomic(path, record, indent=True)
    return path


def settings_lines(record: dict) -> list[str]:
    """The record as Markdown list lines: version, each setting, each input with its short hash (for reports)."""
    lines = [f"- toolkit version: {record['toolkit_version']}"]
    lines += [f"- {name}: {value}" for name, value in record["settings"].items()]
    lines += [f"- {name}: `{info['path']}` (sha256 {info['sha256'][:12]})" for name, info in record["inputs"].items()]
    return lines
