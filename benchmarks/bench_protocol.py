"""Effect, on the demo world, of each switch of ``--protocol authors`` (and of the kept batching choices).

    python benchmarks/bench_protocol.py --dataset DEMO/dataset --features DEMO/features.h5 --out OUT

Each variant trains one row over seeds 0, 1, 2 with the demo's schedule (20 epochs of 8 images per step,
``--epochs`` / ``--images-per-step``) twice per seed, alternately: as ``--protocol paper`` builds it and
with the one switch the variant names. It prints mAP@0.5 mean ± sample std over the seeds (as the
benchmark's tables) on ground-truth boxes and on detections, and the fit-time ratio of the two:

* ``ranker-scoring``: the ranker scored as the authors' code (``model.rank_n = "global"``);
* ``ranker-schedule``: the ranker's learning rate stepped down tenfold in its last two epochs;
* ``ranker-authors``: both (the ranker of ``--protocol authors``);
* ``classifier-head``: the classifier's two-logit softmax head (``model.two_logit``);
* ``box-swap``: row (h) on the authors' box normalisation (``model.box_normalisation = "swapped"``);
* ``per-image-clip``: row (f) with each image's gradient clipped (``training.clip = "per-image"``);
* ``one-image``: row (f) on one image per step instead of 8;
* ``cap-replacement``: row (f) with the 64-object cap drawn with replacement (``--cap`` lowers the cap
  so that it binds on a world of small images).
"""

from __future__ import annotations

import argparse
import copy
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from cocotasks.io.atomic import write_json_atomic
from cocotasks.model.threads import configure_threads

SEEDS = (0, 1, 2)


def variants(epochs: int, cap: int) -> dict[str, tuple[str, dict, dict]]:
    """Variant name -> (row, model changes, training changes) against the row of ``--protocol paper``."""
    from cocotasks.model.presets import preset

    stepped = preset("ranker", "authors")[1].stretched(epochs).learning_rates
    return {
        "ranker-scoring": ("ranker", {"rank_n": "global"}, {}),
        "ranker-schedule": ("ranker", {}, {"learning_rates": stepped}),
        "ranker-authors": ("ranker", {"rank_n": "global"}, {"learning_rates": stepped}),
        "classifier-head": ("classifier", {"two_logit": True}, {}),
        "box-swap": ("no-visual-box", {"box_normalisation": "swapped"}, {}),
        "per-image-clip": ("proposed-fusion", {}, {"clip": "per-image"}),
        "one-image": ("proposed-fusion", {}, {"images_per_step": 1}),
        "cap-replacement": ("proposed-fusion", {}, {"cap_replacement": True, "max_objects_per_image": cap}),
    }


# model settings read only when scoring: a variant changing only these reuses the paper row's fit
PREDICT_ONLY = {"rank_n"}


class Fits:
    """Fitted estimators and their fit seconds by (row, training-relevant changes, seed), each fitted once."""

    def __init__(self, schedule: dict, train) -> None:
        self.schedule, self.train, self.done = schedule, train, {}

    def get(self, row: str, model: dict, training: dict, seed: int) -> tuple[object, float]:
        """The row of ``--protocol paper`` with ``model`` / ``training`` changes, fitted on ``seed``."""
        from cocotasks.baselines.rows import EstimatorOptions, make_estimator
        from cocotasks.model import GGNNEstimator

        fitted = {k: v for k, v in model.items() if k not in PREDICT_ONLY}
        key = (row, tuple(sorted(fitted.items())), tuple(sorted(training.items())), seed)
        if key not in self.done:
            base = make_estimator(row, seed, EstimatorOptions(training=self.schedule))
            estimator = GGNNEstimator(replace(base.model, **fitted), replace(base.training, **training), seed=seed)
            started = time.perf_counter()
            estimator.fit(self.train)
            self.done[key] = (estimator, time.perf_counter() - started)
        estimator, seconds = self.done[key]
        scored = copy.copy(estimator)
        scored.model = replace(estimator.model, **{k: v for k, v in model.items() if k in PREDICT_ONLY})
        return scored, seconds


def compare(row: str, model: dict, training: dict, fits: Fits, tests: dict, ground_truth: dict) -> dict:
    """mAP@0.5 per setting over the seeds and the mean fit seconds, of the paper row and of the variant
    (fitted alternately per seed; the paper row's fit is shared by the variants of the same row)."""
    from cocotasks.baselines.tables import seed_spread
    from cocotasks.evaluate import evaluate_results, mean_ap

    base_training = {k: v for k, v in training.items() if k == "max_objects_per_image"}
    scores = {side: {s: [] for s in tests} for side in ("paper", "variant")}
    seconds = {"paper": [], "variant": []}
    for seed in SEEDS:
        for side, changes in (("paper", ({}, base_training)), ("variant", (model, training))):
            estimator, fit_seconds = fits.get(row, *changes, seed)
            seconds[side].append(fit_seconds)
            for setting, test in tests.items():
                scores[side][setting].append(mean_ap(evaluate_results(ground_truth,
                                                                     estimator.predict_results(test)).values()))
    return {side: {"map50": {s: seed_spread(v) for s, v in scores[side].items()},
                   "fit_seconds": float(np.mean(seconds[side]))} for side in scores}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", type=Path, required=True, help="folder with annotations/ and detections_test.json")
    parser.add_argument("--features", type=Path, default=None, help="feature file (rows on φ need it)")
    parser.add_argument("--out", type=Path, required=True, help="where protocol.json goes")
    parser.add_argument("--variants", default=",".join(variants(20, 64)))
    parser.add_argument("--epochs", type=int, default=20)
    parser.add_argument("--images-per-step", type=int, default=8)
    parser.add_argument("--cap", type=int, default=64, help="max_objects_per_image of cap-replacement")
    args = parser.parse_args()
    configure_threads(None)
    from cocotasks.io.feature_file import FeatureCache
    from cocotasks.io.objects import read_split
    from cocotasks.split import load_split

    annotations, detections = args.dataset / "annotations", args.dataset / "detections_test.json"
    ground_truth = read_split(annotations, "test")
    features = FeatureCache(args.features) if args.features else None  # read once for every split
    train = load_split(annotations, "train", features=features)
    tests = {"gt": load_split(annotations, "test", features=features),
             "detections": load_split(annotations, "test", features=features, detections=detections)}
    schedule = {"epochs": args.epochs, "images_per_step": args.images_per_step}
    table = variants(args.epochs, args.cap)
    fits = Fits(schedule, train)
    report = {}
    for name in args.variants.split(","):
        row, model, training = table[name]
        result = compare(row, model, training, fits, tests, ground_truth)
        report[name] = {"row": row, "model": model, "training": training, **result}
        paper, variant = result["paper"], result["variant"]
        line = "  ".join(f"{s}: {paper['map50'][s][0]:.3f} ± {paper['map50'][s][1]:.3f} -> "
                         f"{variant['map50'][s][0]:.3f} ± {variant['map50'][s][1]:.3f}" for s in tests)
        print(f"{name} ({row}, seeds {SEEDS}): {line}; fit {paper['fit_seconds']:.1f} s -> "
              f"{variant['fit_seconds']:.1f} s ({variant['fit_seconds'] / paper['fit_seconds']:.2f}x)", flush=True)
        write_json_atomic(args.out / "protocol.json", report, indent=True)


if __name__ == "__main__":
    main()
