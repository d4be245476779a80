"""The scene transformer's ablation on a demo world (issue 27): layers, heads, the box, the score bias, the image token.

    python benchmarks/bench_scene_transformer.py --demo demo-out            # a `cocotasks demo` output folder
    python benchmarks/bench_scene_transformer.py --demo demo-out --seeds 0,1,2 --variants layers1,heads1

Every variant is the `scene-transformer` row without its image token (``base``: 2 layers, 4 heads, the box code,
the score bias) with one setting changed (``image-token`` is the row itself), trained as the demo trains its learned
rows (its epochs and images per step) and evaluated on ground-truth boxes and on the detections, with the main
head alone (the row) and fused with the auxiliary head (the `-fusion` row: fusion only changes the test, so
one fit gives both). The GGNN's rows (e) and (f) are fitted the same way beside it. Prints a Markdown table of
mean ± std of mAP@0.5 over the seeds, one line per variant as it finishes (``--json`` also keeps every seed's
figures).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

GGNN = "ggnn"  # the proposed GGNN, rows (e) and (f)
BASE = {"image_token": False}  # the ablation's base: the preset without its image token
VARIANTS: dict[str, dict] = {
    "base": {},
    "layers1": {"layers": 1},
    "layers4": {"layers": 4},
    "heads1": {"heads": 1},
    "heads8": {"heads": 8},
    "no-box": {"box_input": False},
    "no-score-bias": {"weighted_aggregation": False},
    "image-token": {"image_token": True},
    "image-token-no-score-bias": {"image_token": True, "weighted_aggregation": False},
}
COLUMNS = ("gt", "det", "gt fusion", "det fusion")


def main() -> None:
    from cocotasks.model.threads import configure_threads

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--demo", required=True, help="a `cocotasks demo` output folder (dataset/, features.h5)")
    parser.add_argument("--seeds", default="0", help="comma-separated seeds")
    parser.add_argument("--variants", help=f"comma-separated names among {GGNN}, {', '.join(VARIANTS)} (default: all)")
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    parser.add_argument("--json", type=Path, help="also write every seed's mAP here")
    args = parser.parse_args()
    chosen = args.variants.split(",") if args.variants else [GGNN, *VARIANTS]
    unknown = sorted(set(chosen) - {GGNN, *VARIANTS})
    if unknown:
        parser.error(f"unknown variants {unknown}; known: {GGNN}, {', '.join(VARIANTS)}")
    configure_threads(args.threads)
    run(Path(args.demo), [int(s) for s in args.seeds.split(",")], chosen, args.json)


def run(demo: Path, seeds: list[int], chosen: list[str], json_out: Path | None) -> None:
    """Fit every chosen variant for every seed; print its table line as it finishes."""
    from cocotasks.baselines.rows import EstimatorOptions, make_estimator
    from cocotasks.baselines.tables import seed_spread
    from cocotasks.evaluate import evaluate_results, mean_ap
    from cocotasks.io.feature_file import FeatureCache
    from cocotasks.pipeline.demo import TRAINING
    from cocotasks.split import load_split

    annotations, cache = demo / "dataset" / "annotations", FeatureCache(demo / "features.h5")
    train = load_split(annotations, "train", features=cache)
    tests = {"gt": load_split(annotations, "test", features=cache)}
    tests["det"] = tests["gt"].with_detections(demo / "dataset" / "detections_test.json", features=cache)
    truth = tests["gt"].task_files
    options = EstimatorOptions(training=TRAINING)
    print(f"{demo}: {train.n_images} train / {tests['gt'].n_images} test images; training overrides {TRAINING}; "
          f"seeds {seeds}")
    print(f"| variant | {' | '.join(COLUMNS)} |\n|---|{'--:|' * len(COLUMNS)}", flush=True)
    found: dict[str, dict[str, list[float]]] = {}
    for name in chosen:
        maps: dict[str, list[float]] = {c: [] for c in COLUMNS}
        for seed in seeds:
            est = make_estimator("proposed" if name == GGNN else "scene-transformer", seed, options)
            if name != GGNN:  # one hyperparameter changed from the base, as set_params would
                est.model = replace(est.model, **{**BASE, **VARIANTS[name]})
            est.fit(train)
            for fusion in (False, True):
                est.model = replace(est.model, fusion=fusion)  # fusion is read at test only
                for setting, data in tests.items():
                    ap = evaluate_results(truth, est.predict_results(data))
                    maps[f"{setting} fusion" if fusion else setting].append(mean_ap(ap.values()))
        found[name] = maps
        cells = ["{:.3f} ± {:.3f}".format(*seed_spread(maps[c])) for c in COLUMNS]
        print(f"| {'GGNN (e) / (f)' if name == GGNN else name} | {' | '.join(cells)} |", flush=True)
        if json_out is not None:
            json_out.write_text(json.dumps(found, indent=1))


if __name__ == "__main__":
    main()
