"""The scene transformer's ablation on a demo world (issue 27): layers, heads, the box, the score bias.

    python benchmarks/bench_scene_transformer.py --demo demo-out            # a `cocotasks demo` output folder
    python benchmarks/bench_scene_transformer.py --demo demo-out --seeds 0,1,2 --variants layers1,heads1

Every variant is the `scene-transformer` row with one setting changed, trained as the demo trains its learned
rows (its epochs and images per step) and evaluated on ground-truth boxes and on the detections; the GGNN's
row (e) is trained beside it for the comparison. Prints mean ± std of mAP@0.5 over the seeds per variant.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np

VARIANTS: dict[str, dict] = {
    "default (2 layers, 4 heads, box, score bias)": {},
    "layers1": {"layers": 1},
    "layers4": {"layers": 4},
    "heads1": {"heads": 1},
    "heads8": {"heads": 8},
    "no box": {"box_input": False},
    "no score bias": {"weighted_aggregation": False},
}


def main() -> None:
    from cocotasks.baselines.rows import EstimatorOptions, make_estimator
    from cocotasks.baselines.tables import seed_spread
    from cocotasks.evaluate import evaluate_task
    from cocotasks.io.jsonio import load_json
    from cocotasks.pipeline.demo import TRAINING
    from cocotasks.split import load_split

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--demo", required=True, help="a `cocotasks demo` output folder (dataset/, features.h5)")
    parser.add_argument("--seeds", default="0", help="comma-separated seeds")
    parser.add_argument("--variants", help="comma-separated variant names (default: all, and the GGNN's (e))")
    args = parser.parse_args()
    demo = Path(args.demo)
    annotations, features = demo / "dataset" / "annotations", demo / "features.h5"
    detections = demo / "dataset" / "detections_test.json"
    seeds = [int(s) for s in args.seeds.split(",")]
    chosen = args.variants.split(",") if args.variants else ["(e) proposed (GGNN)", *VARIANTS]
    train = load_split(annotations, "train", features=features)
    tests = {"gt": load_split(annotations, "test", features=features),
             "det": load_split(annotations, "test", features=features, detections=detections)}
    truth = {t: load_json(annotations / f"task_{t}_test.json") for t in train.tasks}
    options = EstimatorOptions(training=TRAINING)
    print(f"{demo}: {train.n_images} train / {tests['gt'].n_images} test images; training overrides {TRAINING}; "
          f"seeds {seeds}")
    print(f"{'variant':48s} {'gt boxes':>16s} {'detections':>16s}")
    for name in chosen:
        maps: dict[str, list[float]] = {"gt": [], "det": []}
        for seed in seeds:
            est = make_estimator("proposed" if name.startswith("(e)") else "scene-transformer", seed, options)
            est.model = replace(est.model, **VARIANTS.get(name, {}))  # one hyperparameter changed, as set_params
            est.fit(train)
            for setting, data in tests.items():
                results = est.predict_results(data)
                aps = [evaluate_task(truth[t], results[t]) for t in data.tasks]
                maps[setting].append(float(np.mean([a for a in aps if a is not None])))
        cells = ["{:.3f} ± {:.3f}".format(*seed_spread(maps[s])) for s in ("gt", "det")]
        print(f"{name:48s} {cells[0]:>16s} {cells[1]:>16s}", flush=True)


if __name__ == "__main__":
    main()
