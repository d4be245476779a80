"""Benchmark of the demo world: generation time, agreement, detector quality, and how far class alone goes.

Run: ``python benchmarks/bench_demo.py [--images 1500] [--seed 0]``. Prints the time of the default world
(target: under 2 minutes) and of ``--small``, the annotation agreement per task (paper: 0.86-0.96), the
simulated detector's COCO AP, and AP@0.5 on ground-truth boxes of three scorers on the test split:
the class prior (fraction of a class's train objects preferred), "pick best class" (SPEC §7) and the
hidden preference model itself (context and attributes) -- the gap between them is what the world
leaves for a context-aware model to learn.
"""

from __future__ import annotations

import argparse
import contextlib
import io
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--images", type=int, default=1500)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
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


if __name__ == "__main__":
    main()
