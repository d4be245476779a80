"""Benchmark: the task-file checks on a COCO-Tasks-sized file, this tree against a revision, in turn.

The file is COCO val2014's 100-image sample (``../shared/data/coco2014/instances_val2014_100.json``)
replicated with new image and annotation ids to 3,600 images (one task's train split) and about
30,000 objects, labelled 0/1 at random (seed 0), with its image list. Each round runs, in a fresh
process per tree, the three ways a task file is checked: ``read_task_file`` (the checked dict every
consumer reads), ``read_task_columns`` (the statistics' columns) and ``cocotasks validate
--annotations --lists``; each is timed as the mean of ``--repeats`` calls after one warm-up, wall and
CPU seconds. Rounds alternate the order of the trees (ABBA); the printed ratios are this tree / REV.

    python benchmarks/bench_validate.py --against main [--rounds 4] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from bench_model import revision_tree

from cocotasks.io.image_lists import image_list_path, write_image_list
from cocotasks.io.jsonio import load_json
from cocotasks.io.task_files import build_task_data, task_file_path, write_task_file

SAMPLE = Path(__file__).resolve().parents[2] / "shared" / "data" / "coco2014" / "instances_val2014_100.json"
COPIES = 36  # 100 images -> 3,600, 839 objects -> 30,204
TIMED = '''
import contextlib, io, json, sys, time
from cocotasks.cli import main
from cocotasks.io.task_files import read_task_file
try:
    from cocotasks.io.task_files import read_task_columns
except ImportError:  # revisions before the format layer
    from cocotasks.io.task_columns import read_task_columns
folder, path, lists, repeats = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])

def validate():
    with contextlib.redirect_stdout(io.StringIO()):
        main(["validate", "--annotations", folder, "--lists", lists])

out = {}
for name, call in (("read_task_file", lambda: read_task_file(path)), ("read_task_columns",
                   lambda: read_task_columns(path)), ("cocotasks validate", validate)):
    call()
    wall, cpu = time.perf_counter(), time.process_time()
    for _ in range(repeats):
        call()
    out[name] = ((time.perf_counter() - wall) / repeats, (time.process_time() - cpu) / repeats)
print(json.dumps(out))
'''


def make_task_file(folder: Path, sample: Path = SAMPLE, copies: int = COPIES) -> Path:
    """Write ``task_1_train.json`` (``copies`` of the sample, new ids) and its image list into ``folder``."""
    coco = load_json(sample)
    image_step = max(img["id"] for img in coco["images"]) + 1
    ann_step = max(ann["id"] for ann in coco["annotations"]) + 1
    images = [{**img, "id": img["id"] + k * image_step} for k in range(copies) for img in coco["images"]]
    anns = [{**ann, "id": ann["id"] + k * ann_step, "image_id": ann["image_id"] + k * image_step}
            for k in range(copies) for ann in coco["annotations"]]
    rng = np.random.default_rng(0)
    labels = dict(zip((a["id"] for a in anns), (rng.random(len(anns)) < 0.2).astype(int).tolist(), strict=True))
    path = task_file_path(folder / "annotations", 1, "train")
    write_task_file(path, build_task_data(images, anns, labels))
    write_image_list(image_list_path(folder / "image_lists", 1, "train"), [img["id"] for img in images])
    return path


def timed_run(site: Path | None, folder: Path, path: Path, repeats: int) -> dict[str, list[float]]:
    """The three checks' mean wall and CPU seconds, in a fresh process on this tree or the one under ``site``."""
    env = {**os.environ, **({"PYTHONPATH": str(site)} if site else {})}
    command = [sys.executable, "-c", TIMED, str(folder / "annotations"), str(path), str(folder / "image_lists"),
               str(repeats)]
    return json.loads(subprocess.run(command, env=env, check=True, capture_output=True, text=True).stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", metavar="REV", help="also time revision REV, in turn")
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        path = make_task_file(folder)
        print(f"{path.name}: {path.stat().st_size / 1e6:.1f} MB, {COPIES * 100} images", flush=True)
        trees = {"this tree": None, **({args.against: revision_tree(args.against, folder / "rev")}
                                       if args.against else {})}
        runs: dict[str, list[dict]] = {name: [] for name in trees}
        for round_ in range(args.rounds):
            for name in list(trees) if round_ % 2 == 0 else list(trees)[::-1]:
                runs[name].append(timed_run(trees[name], folder, path, args.repeats))
                print(f"round {round_ + 1}, {name}: " + ", ".join(f"{k} {w * 1e3:.0f} ms (CPU {c * 1e3:.0f})"
                                                                for k, (w, c) in runs[name][-1].items()), flush=True)
    means = {name: {k: np.mean([r[k] for r in rs], axis=0) for k in rs[0]} for name, rs in runs.items()}
    for name, figures in means.items():
        print(f"{name}: " + ", ".join(f"{k} {w * 1e3:.0f} ms (CPU {c * 1e3:.0f} ms)" for k, (w, c) in figures.items()))
    if args.against:
        ours, theirs = means["this tree"], means[args.against]
        for k in ours:
            print(f"this tree / {args.against}, {k}: wall {ours[k][0] / theirs[k][0]:.2f}, "
                  f"CPU {ours[k][1] / theirs[k][1]:.2f}")


if __name__ == "__main__":
    main()
