"""Benchmarks of the demo: the world, and how the demo's benchmark stage uses two cores.

``python benchmarks/bench_demo.py world [--images 1500] [--seed 0]`` prints the time of the default world
(target: under 2 minutes) and of ``--small``, the annotation agreement per task (paper: 0.86-0.96), the
simulated detector's COCO AP, and AP@0.5 on ground-truth boxes of three scorers on the test split:
the class prior (fraction of a class's train objects preferred), "pick best class" (SPEC §7) and the
hidden preference model itself (context and attributes) -- the gap between them is what the world
leaves for a context-aware model to learn.

``python benchmarks/bench_demo.py fits --demo demo-out [--rows proposed,classifier] [--seeds 0,1] [--epochs 2]``
fits the rows on a finished demo's dataset and features as the demo's benchmark stage does, in turn (ABAB,
``--repeats``) in one process with as many torch threads as cores, and in one forked worker process per
core with one thread each; it prints wall-clock and CPU seconds (this process and its workers) of each and
their ratio, and checks that both give the same tables.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import orjson
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

from cocotasks.demo.preferences import Instance, preferred
from cocotasks.demo.world import generate_world
from cocotasks.evaluate import evaluate_task
from cocotasks.io.task_files import read_task_file


def detector_ap(world: Path) -> tuple[float, float]:
    """COCO AP and AP@0.5 of the simulated detections against all classes of the val split."""
    with contextlib.redirect_stdout(io.StringIO()):
        gt = COCO(str(world / "instances_val.json"))
        evaluator = COCOeval(gt, gt.loadRes(str(world / "detections_test.json")), "bbox")
        evaluator.evaluate()
        evaluator.accumulate()
        evaluator.summarize()
    return float(evaluator.stats[0]), float(evaluator.stats[1])


def class_prior(train: dict) -> dict[int, float]:
    """Fraction of each class's train objects that the majority preferred."""
    yes: dict[int, int] = defaultdict(int)
    total: dict[int, int] = defaultdict(int)
    for ann in train["annotations"]:
        yes[ann["COCO_category_id"]] += ann["category_id"]
        total[ann["COCO_category_id"]] += 1
    return {c: yes[c] / total[c] for c in total}


def scorers(task: int, test: dict, prior: dict[int, float], attributes: dict[int, Instance]) -> dict[str, list[dict]]:
    """Results on ground-truth boxes of the three scorers for one task's test split."""
    by_image: dict[int, list[dict]] = defaultdict(list)
    for ann in test["annotations"]:
        by_image[ann["image_id"]].append(ann)
    out: dict[str, list[dict]] = {"class prior": [], "pick best class": [], "hidden model": []}
    for image_id, anns in by_image.items():
        objects = [a for a in anns if not a["iscrowd"]]
        truth = preferred(task, [attributes[a["id"]] for a in objects])
        best = max((prior.get(a["COCO_category_id"], 0.0) for a in objects), default=0.0)
        for ann, chosen in zip(objects, truth, strict=True):
            p = prior.get(ann["COCO_category_id"], 0.0)
            row = {"image_id": image_id, "category_id": 1, "bbox": ann["bbox"]}
            out["class prior"].append({**row, "score": p})
            if p > 0 and p == best:
                out["pick best class"].append({**row, "score": p})
            out["hidden model"].append({**row, "score": float(chosen)})
    return out


def world_benchmark(args: argparse.Namespace) -> None:
    """Time, agreement, detector AP and the three scorers of a generated world."""
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        generate_world(Path(tmp) / "small", seed=args.seed, small=True, progress=False)
        small_s = time.perf_counter() - start
        start = time.perf_counter()
        world = generate_world(Path(tmp) / "default", images=args.images, seed=args.seed, progress=False)
        default_s = time.perf_counter() - start
        size_mb = sum(p.stat().st_size for p in world.rglob("*") if p.is_file()) / 1e6
        print(f"--small world: {small_s:.1f} s; {args.images}-image world: {default_s:.1f} s "
              f"({default_s / 120:.0%} of the 2-minute target), {size_mb:.0f} MB")
        summary = orjson.loads((world / "world.json").read_bytes())
        attributes = {int(k): Instance(**v) for k, v in summary["attributes"].items()}
        ap, ap50 = detector_ap(world)
        print(f"simulated detector on val: AP {ap:.3f}, AP@0.5 {ap50:.3f}")
        print(f"{'task':>4} {'agree train':>11} {'agree test':>10} {'class prior':>11} {'best class':>10} "
              f"{'hidden model':>12}")
        rows = {(t["task"], t["split"]): t for t in summary["tasks"]}
        means = defaultdict(list)
        for task in sorted({t for t, _ in rows}):
            train = read_task_file(world / "annotations" / f"task_{task}_train.json")
            test = read_task_file(world / "annotations" / f"task_{task}_test.json")
            results = scorers(task, test, class_prior(train), attributes)
            aps = {name: evaluate_task(test, res) for name, res in results.items()}
            for name, value in aps.items():
                if value is not None:
                    means[name].append(value)
            cells = " ".join(f"{aps[n]:>{w}.3f}" if aps[n] is not None else f"{'-':>{w}}"
                             for n, w in (("class prior", 11), ("pick best class", 10), ("hidden model", 12)))
            print(f"{task:>4} {rows[(task, 'train')]['agreement']:>11.3f} {rows[(task, 'test')]['agreement']:>10.3f} "
                  f"{cells}")
        print("mean AP@0.5 on ground-truth boxes: " + ", ".join(f"{n} {np.mean(v):.3f}" for n, v in means.items()))


def fits_benchmark(args: argparse.Namespace) -> None:
    """The demo's fits in one process with every core as a thread, against one worker process per core."""
    from cocotasks.model.threads import configure_threads

    policy = configure_threads(None)  # as the demo: before torch loads
    import torch

    from cocotasks.baselines.benchmark import BenchmarkInputs, run_benchmark
    from cocotasks.baselines.rows import EstimatorOptions
    from cocotasks.pipeline.demo import cpu_seconds

    cores = len(os.sched_getaffinity(0))
    demo = Path(args.demo)
    inputs = BenchmarkInputs(demo / "dataset" / "annotations", demo / "features.h5",
                             detections=demo / "dataset" / "detections_test.json")
    options = EstimatorOptions(training={"images_per_step": 8, "epochs": args.epochs})
    rows, seeds = args.rows.split(","), [int(s) for s in args.seeds.split(",")]
    measured: dict[str, list[tuple[float, float]]] = {"threads": [], "processes": []}
    tables = {}
    for repeat in range(args.repeats):
        for way in measured:
            torch.set_num_threads(cores if way == "threads" else 1)
            with tempfile.TemporaryDirectory() as out:
                start, cpu = time.perf_counter(), cpu_seconds()
                report = run_benchmark(inputs, out, rows=rows, seeds=seeds, options=options, progress=False,
                                       workers=1 if way == "threads" else cores)
                measured[way].append((time.perf_counter() - start, cpu_seconds() - cpu))
            tables[way] = report.markdown
            print(f"repeat {repeat + 1} {way:>9}: {measured[way][-1][0]:.1f} s wall, {measured[way][-1][1]:.1f} s CPU",
                  flush=True)
    wall = {way: float(np.median([w for w, _ in m])) for way, m in measured.items()}
    cpu = {way: float(np.median([c for _, c in m])) for way, m in measured.items()}
    print(f"{len(rows)} rows x {len(seeds)} seeds x {args.epochs} epochs on {cores} cores, OpenMP threads {policy} "
          f"(median of {args.repeats}): "
          f"1 process x {cores} threads {wall['threads']:.1f} s wall / {cpu['threads']:.1f} s CPU; "
          f"{cores} processes x 1 thread {wall['processes']:.1f} s wall / {cpu['processes']:.1f} s CPU; "
          f"processes {wall['threads'] / wall['processes']:.2f}x faster; same tables: "
          f"{tables['threads'] == tables['processes']}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    world = commands.add_parser("world", help="the generated world: time, agreement, detector, scorers")
    world.add_argument("--images", type=int, default=1500)
    world.add_argument("--seed", type=int, default=0)
    fits = commands.add_parser("fits", help="the demo's fits: one process of N threads against N processes")
    fits.add_argument("--demo", required=True, help="a finished `cocotasks demo --out` folder")
    fits.add_argument("--rows", default="proposed,classifier")
    fits.add_argument("--seeds", default="0,1")
    fits.add_argument("--epochs", type=int, default=2)
    fits.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    (world_benchmark if args.command == "world" else fits_benchmark)(args)


if __name__ == "__main__":
    main()
