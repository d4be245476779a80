"""Benchmark quality control on the demo world: accuracy against the hidden truth and votes per item.

Run: ``python benchmarks/bench_quality.py [--images 800] [--careful 10] [--unreliable 4] [--keep DIR]
[--refit] [--policy] [--plot FILE]``.
Generates a demo world (not timed), lets a crowd of careful annotators plus unreliable ones (random
clickers and contrarians in turns; the default, 4 of 14, is 2 in 7) vote on every (task, image), and
compares majority of 5, Dawid–Skene of 5 (per task and once over the campaign), majority of 7,
majority with adaptive redundancy and majority after suspension by gold; then Dawid–Skene of a fixed
K = 3, 5, 7 and stop when confident (:mod:`cocotasks.stopping`, simulated vote by vote) at C = 0.9, 0.95,
0.99, with and without qualification, on the crowd and on its clean twin. Goals (issue 15, 2 unreliable
annotators in 7): the best method within 0.5 point of the clean crowd's majority of 5; adaptive
redundancy as accurate as a fixed 7 with at most 6 votes per item. Goals (issue 28): the unreliable crowd
at least 0.985 with at most 4.0 votes per item, the clean crowd at least 0.99 with at most 3.5.
``--refit``: how long a refit of the annotator model takes at 5k, 50k and 250k votes, and what refitting
every 100 or 500 votes (and the trial's schedule) costs against refitting after every ballot, on the first
400 items. ``--policy``: completion-first against least-confident-first (accuracy, votes, items left
half-done).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from cocotasks.demo.quality_trial import (
    CLEAN,
    STOP_SERIES,
    TrialItem,
    TrialSettings,
    crowd,
    majority_curve,
    run_trial,
    split_gold,
    stopping_rows,
    trial_campaign,
    trial_items,
)
from cocotasks.demo.queue_simulation import Campaign, first_votes, simulate_queue
from cocotasks.demo.world import generate_world
from cocotasks.pipeline.quality_stage import accuracy_plot
from cocotasks.stopping import POLICIES, StopRule, fit_model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--images", type=int, default=800)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--careful", type=int, default=10)
    parser.add_argument("--unreliable", type=int, default=4)
    parser.add_argument("--agreement-target", type=float, default=0.65)
    parser.add_argument("--keep", type=Path, help="write the world here (reused when already there)")
    parser.add_argument("--refit", action="store_true", help="time refits and compare refit intervals")
    parser.add_argument("--policy", action="store_true", help="compare which-item-next policies")
    parser.add_argument("--plot", type=Path, help="write the accuracy-against-votes plot here (.png)")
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
        start = time.perf_counter()
        stopping = stopping_rows(items, settings)
        stop_seconds = time.perf_counter() - start
    kinds = [a.kind for a in crowd(settings, args.seed)[0]]
    print(f"{len(items)} (task, image) items, {sum(len(i.truth) for i in items)} objects; crowd of {len(kinds)}: "
          f"{kinds.count('careful')} careful, {kinds.count('random')} random clickers, "
          f"{kinds.count('contrarian')} contrarians; {settings.gold_rate:.0%} of items are gold ({seconds:.0f} s)")
    print(f"  {'method':<100s} {'accuracy':>8s} {'votes/item':>10s}")
    for row in rows + [r for r in curve if r.method not in {x.method for x in rows}] + stopping:
        print(f"  {row.method:<100s} {row.accuracy:8.4f} {row.votes_per_item:10.2f}")
    print(f"(the rows before the stop rule in {seconds:.1f} s, the stop-rule block in {stop_seconds:.1f} s)")
    clean = rows[0].accuracy
    best = max(rows[1:], key=lambda r: r.accuracy)
    print(f"goal 1: best method ({best.method}) {100 * (clean - best.accuracy):+.2f} points below the clean crowd's "
          f"majority (goal: at most 0.5) -> {'met' if clean - best.accuracy <= 0.005 else 'NOT met'}")
    fixed = next(r for r in rows if r.method == f"majority of {settings.annotators_per_item + 2}")
    for row in (r for r in rows if "adaptive" in r.method):
        met = row.accuracy >= fixed.accuracy and row.votes_per_item <= 6
        print(f"goal 2: {row.method}: {row.accuracy:.4f} at {row.votes_per_item:.2f} votes/item vs fixed 7 "
              f"{fixed.accuracy:.4f} (goal: >= with <= 6 votes) -> {'met' if met else 'NOT met'}")
    for clean, accuracy, votes in ((False, 0.985, 4.0), (True, 0.99, 3.5)):
        within = [r for r in stopping if r.series.startswith(STOP_SERIES) and r.series.endswith(CLEAN) == clean
                  and r.votes_per_item <= votes]
        best = max(within, key=lambda r: r.accuracy, default=None)
        print(f"issue 28, {'clean' if clean else 'unreliable'} crowd: best stop rule within {votes} votes/item: "
              + (f"{best.method}: {best.accuracy:.4f} at {best.votes_per_item:.2f}" if best else "none")
              + f" (goal: >= {accuracy}) -> {'met' if best and best.accuracy >= accuracy else 'NOT met'}")
    if args.plot:
        print(f"plot: {accuracy_plot(rows + stopping, curve, args.plot)}")
    if args.refit:
        refit_study(items, settings)
    if args.policy:
        policy_study(items, settings)


def refit_study(items: list[TrialItem], settings: TrialSettings) -> None:
    """Seconds per refit at three campaign sizes; refit intervals against a refit after every ballot."""
    names = sorted(items[0].order)
    campaign_items = split_gold(items, settings)[0]
    campaign = trial_campaign(campaign_items, names)
    every = first_votes(campaign, len(names))
    for size in (5_000, 50_000, 250_000):
        table = every.select(np.arange(every.n_votes) < size)
        timings = []
        for _ in range(3):
            start = time.perf_counter()
            fit_model(table)
            timings.append(time.perf_counter() - start)
        print(f"refit at {table.n_votes} votes: {min(timings):.3f} s (best of 3)")
    k, m = settings.stop_annotators
    rule = StopRule(k, m, settings.stop_confidences[-1])
    first = min(400, len(campaign.order))  # (a small world has fewer items)
    small = Campaign(campaign.names, campaign.start[:first + 1], campaign.votes[:campaign.start[first]],
                     campaign.truth[:campaign.start[first]], campaign.order[:first])
    schedules = [("after every ballot", 1, 0.0), ("every 100 votes", 100, 0.0), ("every 500 votes", 500, 0.0),
                 (f"every {settings.refit_every} votes or {settings.refit_growth:.0%} more (the trial's)",
                  settings.refit_every, settings.refit_growth)]
    for name, every_votes, growth in schedules:
        start = time.perf_counter()
        result = simulate_queue(small, rule, every_votes, settings.policy, refit_growth=growth)
        print(f"  first {first} items, C {rule.confidence:g}, refit {name}: accuracy {result.accuracy:.4f}, "
              f"{result.votes_per_item:.3f} votes/item ({time.perf_counter() - start:.1f} s)")


def policy_study(items: list[TrialItem], settings: TrialSettings) -> None:
    """Completion-first against least-confident-first on both crowds at each C."""
    names = sorted(items[0].order)
    campaign_items = split_gold(items, settings)[0]
    k, m = settings.stop_annotators
    for clean in (False, True):
        campaign = trial_campaign(campaign_items, names, clean)
        for c in settings.stop_confidences:
            for policy in POLICIES:
                start = time.perf_counter()
                result = simulate_queue(campaign, StopRule(k, m, c), settings.refit_every, policy,
                                        refit_growth=settings.refit_growth)
                print(f"  {'clean' if clean else 'unreliable'} crowd, C {c:g}, {policy:<22s}: accuracy "
                      f"{result.accuracy:.4f} at {result.votes_per_item:.2f} votes/item; items half-done: at most "
                      f"{result.half_done.max()}, on average {result.half_done.mean():.1f} "
                      f"({time.perf_counter() - start:.1f} s)")


if __name__ == "__main__":
    main()
