"""The whole baselines benchmark on the default demo world: wall time, and the paper's ordering on gt boxes.

    python benchmarks/bench_baselines.py [--world DIR] [--seeds 0,1,2] [--detector-iterations N]

Makes the demo world and its feature cache when the folder lacks them (not counted in the benchmark
time), then runs every row (3 seeds, ground-truth boxes and detections, the detector trained once) into
WORLD/benchmark (emptied first) and prints Tables 2 and 3, the time against the 15-minute target, and whether the
ordering pick best class < classifier < joint classifier < joint + class < joint GGNN + class holds.
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

import torch

from cocotasks.baselines.benchmark import BenchmarkInputs, run_benchmark
from cocotasks.baselines.rows import ROWS, EstimatorOptions
from cocotasks.cli import main as cocotasks_main
from cocotasks.demo.world import generate_world

TARGET_SECONDS = 15 * 60
PAPER_ORDER = ("pick-best-class", "classifier", "joint-classifier", "joint-classifier-class", "joint-ggnn-class")


def ensure_world(world: Path) -> float:
    """Generate the default demo world and its features where missing; returns the seconds spent."""
    start = time.perf_counter()
    if not (world / "world.json").is_file():
        generate_world(world, progress=True)
    if not (world / "features.h5").is_file():
        try:
            cocotasks_main(["features", "--annotations", str(world / "annotations"), "--images",
                            str(world / "images"), "--detections", str(world / "detections_test.json"),
                            "--out", str(world / "features.h5")])
        except SystemExit as exc:
            if exc.code:
                raise
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", type=Path, default=Path(tempfile.gettempdir()) / "cocotasks-bench-world")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--rows", default=",".join(ROWS))
    parser.add_argument("--detector-iterations", type=int, default=100)
    parser.add_argument("--detector-size", type=int, default=224)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--images-per-step", type=int, default=8,
                        help="for every learned row (the presets' 32 leave the joint rows undertrained here)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    prepare = ensure_world(args.world)
    out = args.world / "benchmark"
    shutil.rmtree(out, ignore_errors=True)  # a fresh folder: nothing reused, the time is the whole benchmark
    options = EstimatorOptions(detector={"iterations": args.detector_iterations, "min_size": args.detector_size,
                                         "max_size": args.detector_size * 5 // 3},
                               training={"images_per_step": args.images_per_step})
    inputs = BenchmarkInputs(args.world / "annotations", args.world / "features.h5",
                             detections=args.world / "detections_test.json", images=args.world / "images")
    start = time.perf_counter()
    report = run_benchmark(inputs, out, args.rows.split(","), [int(s) for s in args.seeds.split(",")], options)
    seconds = time.perf_counter() - start
    print(report.markdown)
    summary = report.tables.summary
    for row in dict.fromkeys(summary["row"]):
        docs = [json.loads(p.read_text()) for p in (out / "runs" / row).glob("*.json")]
        fits = {d["seed"]: d["fit_seconds"] for d in docs}
        print(f"  {row:<24} fit {sum(fits.values()):7.1f} s, predict+evaluate "
              f"{sum(d['predict_seconds'] for d in docs):6.1f} s")
    print(f"world and features prepared in {prepare:.0f} s (not counted)")
    print(f"benchmark: {report.computed} results in {seconds:.0f} s = {seconds / 60:.1f} min; "
          f"target {TARGET_SECONDS / 60:.0f} min: {'met' if seconds <= TARGET_SECONDS else 'MISSED'} "
          f"(ratio {seconds / TARGET_SECONDS:.2f})")
    gt = summary[summary["setting"] == "gt"].set_index("row")["mean"]
    ordered = [r for r in PAPER_ORDER if r in gt.index]
    values = [gt[r] for r in ordered]
    holds = all(a < b for a, b in zip(values, values[1:], strict=False))
    print("ordering on ground-truth boxes: " + " < ".join(f"{ROWS[r].label} {gt[r]:.3f}" for r in ordered)
          + f": {'reproduced' if holds else 'NOT reproduced'}")
    print(f"tables, chart and report.md: {out}")


if __name__ == "__main__":
    main()
