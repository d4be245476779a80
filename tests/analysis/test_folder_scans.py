"""`cocotasks stats` lists the annotations folder once, and reads each task file once."""

from __future__ import annotations

from pathlib import Path

import pytest

from cocotasks.analysis.inputs import load_dataset
from cocotasks.io import task_files


def test_the_folder_is_listed_once_and_each_file_read_once(world, monkeypatch: pytest.MonkeyPatch) -> None:
    listings, reads = [], []
    glob, read = Path.glob, task_files.read_json_bytes
    monkeypatch.setattr(Path, "glob", lambda self, pattern: (listings.append(pattern), glob(self, pattern))[1])
    monkeypatch.setattr(task_files, "read_json_bytes", lambda path: (reads.append(Path(path).name), read(path))[1])
    dataset = load_dataset(world[0])
    assert dataset.splits == ["train", "test"] and dataset.tasks == [1, 2]
    assert listings == ["task_*_*.json"]
    assert sorted(reads) == ["task_1_test.json", "task_1_train.json", "task_2_test.json", "task_2_train.json"]
