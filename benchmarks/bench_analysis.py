"""Benchmark ``cocotasks stats`` on a COCO-Tasks-sized input (target: Table 1 + agreement ≤ 5 s).

Writes a synthetic released-format dataset (≈40,000 images, 14 tasks × 4,500 task-images,
≈500,000 task-object rows) and 5 votes per object into a temporary folder (not timed), then times
each stage of the statistics and prints the row counts. With ``--against REV`` the same data is timed
with this tree's code and with git revision REV's (its own copy of this script), alternately, ``--rounds``
times each, and the ratio of the Table 1 + agreement times is printed.

    python benchmarks/bench_analysis.py [--images 40000] [--keep DIR] [--against main [--rounds 3]]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_model import revision_tree  # a sibling script

from cocotasks.analysis.agreement import agreement_by_task, annotator_agreement, dawid_skene_flips
from cocotasks.analysis.figures import chosen_by_class_figure, preferred_per_image_figure, render
from cocotasks.analysis.inputs import load_dataset, load_votes
from cocotasks.analysis.table1 import table1, task_names
from cocotasks.categories import coco_categories
from cocotasks.class_priors import class_priors
from cocotasks.io.task_files import build_task_data, task_file_path, write_task_file
from cocotasks.io.votes import write_votes
from cocotasks.vote_table import VoteTable

TASKS = range(1, 15)
TARGET_S = 5.0


def write_dataset(root: Path, n_images: int, seed: int = 0) -> tuple[Path, list[Path]]:
    """Synthetic COCO-Tasks: 3,600 train / 900 test images per task, votes of 5 of 40 annotators."""
    rng = np.random.default_rng(seed)
    classes = np.array([c["id"] for c in coco_categories()])
    n_train = int(n_images * 0.76)
    per_image = rng.poisson(7.0, n_images) + 1
    first = np.concatenate([[0], np.cumsum(per_image)])
    object_class = rng.choice(classes, first[-1])
    objects = {}
    for image in range(n_images):
        objects[image] = []
        for ann in range(first[image], first[image + 1]):
            x, y = float(rng.integers(0, 500)), float(rng.integers(0, 340))
            objects[image].append({"id": ann + 1, "image_id": image + 1, "category_id": int(object_class[ann]),
                                   "iscrowd": 0, "area": 400.0, "bbox": [x, y, 20.0, 20.0],
                                   "segmentation": [[x, y, x + 20, y, x + 20, y + 20, x, y + 20]]})
    annotations = root / "annotations"
    votes = {"train": {}, "test": {}}
    annotators = [f"annotator{i:02d}" for i in range(40)]
    for task in TASKS:
        useful = set(rng.choice(classes, 8, replace=False).tolist())
        for split, pool, count in (("train", range(n_train), 3600), ("test", range(n_train, n_images), 900)):
            chosen = rng.choice(np.array(pool), min(count, len(pool)), replace=False)
            images, anns, task_votes = [], [], {}
            for image in chosen.tolist():
                images.append({"id": image + 1, "width": 640, "height": 480, "file_name": f"{image + 1}.jpg"})
                anns += objects[image]
                raters = [str(r) for r in rng.choice(annotators, 5, replace=False)]
                truth = {a["id"]: int(a["category_id"] in useful and rng.random() < 0.6) for a in objects[image]}
                flips = rng.random((5, len(truth))) < 0.05
                task_votes[image + 1] = {
                    r: {a: v ^ int(flips[i, j]) for j, (a, v) in enumerate(truth.items())}
                    for i, r in enumerate(raters)
                }
            table = VoteTable.from_votes({task: task_votes})  # the project's one majority rule: ≥ 3 of the 5 votes
            labels = dict(zip(table.keys[:, 2].tolist(), table.majority().tolist(), strict=True))
            write_task_file(task_file_path(annotations, task, split), build_task_data(images, anns, labels))
            votes[split][task] = task_votes
    paths = []
    for split, split_votes in votes.items():
        paths.append(root / f"votes_{split}.json")
        write_votes(paths[-1], split_votes)
    return annotations, paths


REQUIRED = re.compile(r"Table 1 \+ agreement \(reading included\): ([0-9.]+) s wall, ([0-9.]+) s cpu")


def required_seconds(tree: Path, data: Path, path: str) -> tuple[float, float]:
    """One run of ``tree``'s copy of this script on ``data``: its Table 1 + agreement wall and cpu times."""
    env = {**os.environ, "PYTHONPATH": path}
    out = subprocess.run([sys.executable, str(tree / "benchmarks" / "bench_analysis.py"), "--keep", str(data)],
                         check=True, capture_output=True, text=True, env=env).stdout
    found = REQUIRED.search(out)
    return float(found.group(1)), float(found.group(2))


def compare(revision: str, data: Path, rounds: int) -> None:
    """This tree against ``revision``, alternately on the same data; prints each time and the ratio of medians."""
    with tempfile.TemporaryDirectory() as tmp:
        site = revision_tree(revision, Path(tmp))
        other = site.parent / "tree"
        here = Path(__file__).resolve().parents[1]
        times: dict[str, list[tuple[float, float]]] = {"this tree": [], revision: []}
        for _ in range(rounds):
            times["this tree"].append(required_seconds(here, data, os.environ.get("PYTHONPATH", "")))
            times[revision].append(required_seconds(other, data, str(site)))
    for name, values in times.items():
        runs = ", ".join(f"{w:.2f} / {c:.2f} s" for w, c in values)
        print(f"  {name:<10s} Table 1 + agreement (wall / cpu): {runs}")
    for n, kind in enumerate(("wall", "cpu")):
        ratio = np.median([v[n] for v in times["this tree"]]) / np.median([v[n] for v in times[revision]])
        print(f"ratio this tree / {revision}, {kind} (medians of {rounds} alternating runs): {ratio:.3f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--images", type=int, default=40_000)
    parser.add_argument("--keep", type=Path, help="write the synthetic data here (reused when already there)")
    parser.add_argument("--against", help="git revision to time against on the same data (e.g. main)")
    parser.add_argument("--rounds", type=int, default=3, help="runs of each side with --against")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or Path(tmp)
        start = time.perf_counter()
        if (root / "votes_test.json").exists():
            annotations, vote_files = root / "annotations", [root / "votes_train.json", root / "votes_test.json"]
        else:
            annotations, vote_files = write_dataset(root, args.images)
            print(f"synthetic data written in {time.perf_counter() - start:.1f} s (not timed)")
        if args.against:
            compare(args.against, root, args.rounds)
            return
        timings, cpu = {}, {}

        def timed(name, fn, *a):
            t0, c0 = time.perf_counter(), time.process_time()
            result = fn(*a)
            timings[name], cpu[name] = time.perf_counter() - t0, time.process_time() - c0
            return result

        dataset = timed("read annotations", load_dataset, annotations)
        votes = timed("read + check votes", load_votes, vote_files, dataset)
        timed("vote counts per object", votes.counts)
        agreement = timed("consistency + Fleiss + Krippendorff", agreement_by_task, votes)
        table = timed("Table 1", table1, dataset, agreement)
        required, required_cpu = sum(timings.values()), sum(cpu.values())
        timed("annotator vs majority", annotator_agreement, votes)
        timed("Dawid–Skene per task", dawid_skene_flips, votes)
        timed("class priors", class_priors, dataset.objects[dataset.objects["split"] == "train"])
        names = task_names(dataset.tasks)
        timed("figures (2, PNG+PDF)", lambda: [render(chosen_by_class_figure(dataset.objects, [4, 10], names)),
                                               render(preferred_per_image_figure(dataset.objects, dataset.images,
                                                                                 [2, 8], names))])
    print(f"rows: {dataset.images['image_id'].nunique()} images, {len(dataset.images)} task-images, "
          f"{len(dataset.objects)} task-object rows, {votes.n_votes} votes, {votes.n_items} voted objects")
    print(f"  {'stage':<38s} {'wall':>8s} {'cpu':>8s}")
    for name, seconds in timings.items():
        print(f"  {name:<38s} {seconds:7.2f}s {cpu[name]:7.2f}s")
    print(f"Table 1 + agreement (reading included): {required:.1f} s wall, {required_cpu:.1f} s cpu "
          f"(target ≤ {TARGET_S:.0f} s, ratio {required / TARGET_S:.2f})")
    print(f"all stages: {sum(timings.values()):.1f} s wall, {sum(cpu.values()):.1f} s cpu")
    print(f"overall consistency {table['annotation_consistency'].iloc[-1]:.3f}, "
          f"Fleiss {table['fleiss_kappa'].iloc[-1]:.3f}, Krippendorff {table['krippendorff_alpha'].iloc[-1]:.3f}")


if __name__ == "__main__":
    main()
