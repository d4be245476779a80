"""Effect, on the demo world, of each deviation from the authors' protocol that the toolkit keeps by choice.

    python benchmarks/bench_protocol.py --dataset demo-out/dataset --features demo-out/features.h5 --out OUT

Each variant trains a row over 3 seeds with 10 epochs of 8 images per step (the demo's schedule until
it moved to 20) and prints mAP@0.5 mean ± sample std over the seeds (as the benchmark's tables) on
ground-truth boxes and on detections beside the toolkit's choice, with the fit time ratio (for the
per-image clip, its cost):

* ``clip``: the exact per-image gradient clip (``training.clip = "per-image"``) vs the default step clip;
* ``one-image``: one image per step (the authors' scheme) vs 8;
* ``box-swap``: row (h) with the authors' box normalisation (x and w by the image height, y and h by
  its width) vs ours (x/W, y/H);
* ``no-crowd``: crowd regions left out of the candidates vs kept (as the authors);
* ``normal-class-init``: the class input initialised N(0, 1) (``nn.Embedding``'s default, the toolkit
  before it followed the authors) vs U(±1/√90).

``--reference BENCH`` reads the toolkit's figures for a row from a ``cocotasks benchmark`` folder run
with the same schedule and seeds (``BENCH/runs/{row}/{setting}_seed{s}.json``) instead of training them.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from cocotasks.io.atomic import write_json_atomic
from cocotasks.model.threads import configure_threads

SEEDS = (0, 1, 2)
SCHEDULE = {"images_per_step": 8, "epochs": 10}


def swap_box_normalisation(data):
    """The split with the authors' box features: x, w divided by the height and y, h by the width."""
    wh = data.image_sizes[data.image_index]
    hw = np.concatenate([wh[:, ::-1], wh[:, ::-1]], axis=1)
    return replace(data, boxes=(data.boxes_xywh / hw).astype(np.float32))


def measure(row: str, training: dict, train, tests: dict, ground_truth: dict) -> dict:
    """mAP@0.5 per setting over the seeds, and the mean fit seconds."""
    from cocotasks.baselines.rows import EstimatorOptions, make_estimator
    from cocotasks.baselines.tables import seed_spread
    from cocotasks.evaluate import evaluate_results

    scores = {setting: [] for setting in tests}
    seconds = []
    for seed in SEEDS:
        started = time.perf_counter()
        estimator = make_estimator(row, seed, EstimatorOptions(training=training)).fit(train)
        seconds.append(time.perf_counter() - started)
        for setting, test in tests.items():
            ap = [v for v in evaluate_results(ground_truth, estimator.predict_results(test)).values() if v is not None]
            scores[setting].append(float(np.mean(ap)))
    return {"map50": {s: seed_spread(v) for s, v in scores.items()},
            "fit_seconds": float(np.mean(seconds))}


def from_benchmark(folder: Path, row: str) -> dict:
    """The figures of ``row`` in a benchmark folder, in :func:`measure`'s form."""
    from cocotasks.baselines.tables import seed_spread

    docs = {s: [json.loads((folder / "runs" / row / f"{s}_seed{seed}.json").read_text()) for seed in SEEDS]
            for s in ("gt", "detections")}
    return {"map50": {s: seed_spread([d["map50"] for d in v]) for s, v in docs.items()},
            "fit_seconds": float(np.mean([d["fit_seconds"] for d in docs["gt"]]))}


@contextlib.contextmanager
def normal_class_init():
    """Build networks whose class table starts N(0, 1), as a plain ``nn.Embedding``."""
    from torch import nn

    from cocotasks.categories import NUM_CLASS_SLOTS
    from cocotasks.model import ggnn

    kept = ggnn.class_encoder
    ggnn.class_encoder = lambda hidden: nn.Embedding(NUM_CLASS_SLOTS, hidden)
    try:
        yield
    finally:
        ggnn.class_encoder = kept


def with_normal_class_init(row: str, train, tests: dict, ground_truth: dict) -> dict:
    with normal_class_init():
        return measure(row, SCHEDULE, train, tests, ground_truth)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", type=Path, required=True, help="folder with annotations/ and detections_test.json")
    parser.add_argument("--features", type=Path, required=True)
    parser.add_argument("--out", type=Path, required=True, help="where protocol.json goes")
    parser.add_argument("--variants", default="clip,one-image,box-swap,no-crowd,normal-class-init")
    parser.add_argument("--reference", type=Path, help="benchmark folder with the toolkit's figures")
    args = parser.parse_args()
    configure_threads(None)
    from cocotasks.io.feature_file import FeatureCache
    from cocotasks.io.objects import read_split
    from cocotasks.split import load_split

    annotations, detections = args.dataset / "annotations", args.dataset / "detections_test.json"
    ground_truth = read_split(annotations, "test")
    features = FeatureCache(args.features)  # read once for every split and variant

    def splits(crowd: bool = True) -> tuple:
        train = load_split(annotations, "train", features=features, crowd=crowd)
        return train, {"gt": load_split(annotations, "test", features=features, crowd=crowd),
                       "detections": load_split(annotations, "test", features=features, detections=detections)}

    train, tests = splits()
    toolkit = functools.cache(lambda row: from_benchmark(args.reference, row) if args.reference
                              else measure(row, SCHEDULE, train, tests, ground_truth))
    variants = {
        "clip": ("proposed-fusion", lambda: measure("proposed-fusion", {**SCHEDULE, "clip": "per-image"}, train,
                                                    tests, ground_truth)),
        "one-image": ("proposed-fusion", lambda: measure("proposed-fusion", {**SCHEDULE, "images_per_step": 1},
                                                         train, tests, ground_truth)),
        "box-swap": ("no-visual-box", lambda: measure("no-visual-box", SCHEDULE, swap_box_normalisation(train),
                                                      {s: swap_box_normalisation(t) for s, t in tests.items()},
                                                      ground_truth)),
        "no-crowd": ("proposed-fusion", lambda: measure("proposed-fusion", SCHEDULE, *splits(crowd=False),
                                                        ground_truth)),
        "normal-class-init": ("proposed-fusion", lambda: with_normal_class_init("proposed-fusion", train, tests,
                                                                                ground_truth)),
    }
    report = {}
    for name in args.variants.split(","):
        row, run = variants[name]
        ours, theirs = toolkit(row), run()
        report[name] = {"row": row, "toolkit": ours, "variant": theirs}
        line = "  ".join(f"{s}: {ours['map50'][s][0]:.3f} ± {ours['map50'][s][1]:.3f} -> "
                         f"{theirs['map50'][s][0]:.3f} ± {theirs['map50'][s][1]:.3f}" for s in ours["map50"])
        print(f"{name} ({row}, seeds {SEEDS}): {line}; fit {ours['fit_seconds']:.1f} s -> "
              f"{theirs['fit_seconds']:.1f} s ({theirs['fit_seconds'] / ours['fit_seconds']:.2f}x)", flush=True)
        write_json_atomic(args.out / "protocol.json", report, indent=True)


if __name__ == "__main__":
    main()
