"""Benchmark quality control on the demo world: accuracy against the hidden truth and votes per item.

Run: ``python benchmarks/bench_quality.py [--images 800] [--careful 10] [--unreliable 4] [--keep DIR]``.
Generates a demo world (not timed), lets a crowd of careful annotators plus unreliable ones (random
clickers and contrarians in turns; the default, 4 of 14, is 2 in 7) vote on every (task, image), and
compares majority of 5, Dawid–Skene of 5 (per task and once over the campaign), majority of 7,
majority with adaptive redundancy and majority after suspension by gold. Goals (issue 15, 2 unreliable
annotators in 7): the best method within 0.5 point of the clean crowd's majority of 5; adaptive
redundancy as accurate as a fixed 7 with at most 6 votes per item.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from cocotasks.demo.quality_trial import TrialSettings, crowd, majority_curve, run_trial, trial_items
from cocotasks.demo.world import generate_world


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--images", type=int, default=800)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--careful", type=int, default=10)
    parser.add_argument("--unreliable", type=int, default=4)
    parser.add_argument("--agreement-target", type=float, default=0.65)
    parser.add_argument("--keep", type=Path, help="write the world here (reused when already there)")
    args = parser.parse_args()
    settings = TrialSettings(careful=args.careful, unreliable=args.unreliable, agreement_target=args.agreement_target,
                             seed=args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        world = args.keep or Path(tmp) / "world"
        if not (world / "world.json").exists():
            start = time.perf_counter()
            generate_world(world, images=args.images, seed=args.seed, progress=True)
            print(f"demo world of {args.images} images in {time.perf_counter() - start:.0f} s (not timed)")
        start = time.perf_counter()
        items = trial_items(world, settings, progress=True)
        rows = run_trial(items, settings)
        rows.insert(-1, run_trial(items, replace(settings, max_annotators_per_item=7))[-2])
        curve = majority_curve(items, settings, [3, 5, 7, 9])
        seconds = time.perf_counter() - start
    kinds = [a.kind for a in crowd(settings, args.seed)[0]]
    print(f"{len(items)} (task, image) items, {sum(len(i.truth) for i in items)} objects; crowd of {len(kinds)}: "
          f"{kinds.count('careful')} careful, {kinds.count('random')} random clickers, "
          f"{kinds.count('contrarian')} contrarians; {settings.gold_rate:.0%} of items are gold ({seconds:.0f} s)")
    print(f"  {'method':<62s} {'accuracy':>8s} {'votes/item':>10s}")
    for row in rows + [r for r in curve if r.method not in {x.method for x in rows}]:
        print(f"  {row.method:<62s} {row.accuracy:8.4f} {row.votes_per_item:10.2f}")
    clean = rows[0].accuracy
    best = max(rows[1:], key=lambda r: r.accuracy)
    print(f"goal 1: best method ({best.method}) {100 * (clean - best.accuracy):+.2f} points below the clean crowd's "
          f"majority (goal: at most 0.5) -> {'met' if clean - best.accuracy <= 0.005 else 'NOT met'}")
    fixed = next(r for r in rows if r.method == f"majority of {settings.annotators_per_item + 2}")
    for row in (r for r in rows if "adaptive" in r.method):
        met = row.accuracy >= fixed.accuracy and row.votes_per_item <= 6
        print(f"goal 2: {row.method}: {row.accuracy:.4f} at {row.votes_per_item:.2f} votes/item vs fixed 7 "
              f"{fixed.accuracy:.4f} (goal: >= with <= 6 votes) -> {'met' if met else 'NOT met'}")


if __name__ == "__main__":
    main()
