"""A small demo world with a synthetic feature cache (random vectors: the tests check mechanics, not quality), and
the benchmark's inputs on it, built and loaded once for the session."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
import torch

from cocotasks.baselines.benchmark import BenchmarkInputs, LoadedData, load_data
from cocotasks.demo.world import generate_world
from cocotasks.io.detections import read_detections
from cocotasks.io.feature_file import FeatureTag, write_feature_file
from cocotasks.io.jsonio import load_json

FEATURE_DIM = 8
TAG = FeatureTag("synthetic", "none", "0" * 64, 224, FEATURE_DIM)
BENCHMARK_TASKS = (1, 2, 3)


def write_synthetic_features(world: Path, path: Path, drop_object: int | None = None) -> None:
    """Random vectors for every annotation of the world's task files, every detection and every image."""
    ids, image_ids = {}, {}
    for task_file in sorted((world / "annotations").glob("task_*.json")):
        for ann in load_json(task_file)["annotations"]:
            ids[ann["id"]] = ann["image_id"]
    if drop_object is not None:
        ids.pop(drop_object)
    image_ids = np.array(list(ids.values()))
    dets = read_detections(world / "detections_test.json")
    rng = np.random.default_rng(0)
    write_feature_file(
        path, TAG, np.array(list(ids)), image_ids, rng.normal(size=(len(ids), FEATURE_DIM)),
        dets["det_id"].to_numpy(), dets["image_id"].to_numpy(), dets[["x", "y", "w", "h"]].to_numpy(),
        rng.normal(size=(len(dets), FEATURE_DIM)), np.unique(image_ids),
        rng.normal(size=(len(np.unique(image_ids)), FEATURE_DIM)))


@pytest.fixture(scope="session")
def small_world(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``cocotasks demo-world --small`` plus ``features.h5`` (synthetic vectors)."""
    world = tmp_path_factory.mktemp("baselines") / "world"
    generate_world(world, small=True, seed=0, progress=False)
    write_synthetic_features(world, world / "features.h5")
    return world


@pytest.fixture(scope="session")
def benchmark_inputs(small_world: Path) -> BenchmarkInputs:
    """The small world's task files, features and detections on :data:`BENCHMARK_TASKS` (files no test writes)."""
    return BenchmarkInputs(small_world / "annotations", small_world / "features.h5",
                           detections=small_world / "detections_test.json", tasks=BENCHMARK_TASKS)


@pytest.fixture(scope="session")
def benchmark_data(benchmark_inputs: BenchmarkInputs) -> LoadedData:
    """:func:`load_data` of :func:`benchmark_inputs` for the rows that read detections, loaded once; its arrays are
    made read-only, so that a test that would change them fails instead of changing them for the next."""
    data = load_data(benchmark_inputs, ["pick-best-class"])
    for split in (data.train, *data.test.values()):
        for f in fields(split):
            value = getattr(split, f.name)
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
    return data


@pytest.fixture(autouse=True)
def one_torch_thread() -> Iterator[None]:
    """One intra-op thread: on a shared 2-core machine more threads make every step many times slower."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
