"""Benchmark: the whole ``cocotasks sample`` process against pycocotools merely loading the same file.

A synthetic instances file the size of COCO train2014 (82,783 images, about 605,000 objects, the 80
classes, COCO-like objects per image, polygon masks and a few crowd RLEs) is generated once into
``--cache`` and reused. Each command runs as its own subprocess; wall time and peak resident memory
(``os.wait4``) are printed with the ratios ours / pycocotools', and CPU time (all threads) as a check
on a busy machine. Two fixtures, both run: ``coco-like`` polygons (about 23 points) and
``few-points`` (about 8), since the masks are most of the file and pycocotools' load time grows with
them. Every mask of a fixture is checked with the annotation
importer's validator when it is generated. Targets: time ratio <= 0.3, memory ratio <= 2.0.

    python benchmarks/bench_sampling.py [--cache /tmp/cocotasks-bench] [--images 82783] [--kinds coco-like]
    python benchmarks/bench_sampling.py --against main --rounds 2   # main's `cocotasks sample` too, in turn
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_model import revision_tree
from tqdm import tqdm

from cocotasks.categories import coco_categories
from cocotasks.io.jsonio import load_json
from cocotasks.overlays import MaskError, display_polygons

TRAIN2014_IMAGES = 82_783
GENERATOR_VERSION = 2  # 2: crowd RLEs are valid masks; files checked by the importer's mask validator
TIME_TARGET = 0.3  # ours / pycocotools' load, on every fixture
POLYGON_POINTS = {"coco-like": 23.0, "few-points": 8.0}  # mean vertices per polygon of each fixture


def class_weights(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """COCO class ids and Zipf-like frequencies, with person by far the most frequent as in COCO."""
    ids = np.array([c["id"] for c in coco_categories()])
    others = rng.permutation(ids[1:])
    weights = 1.0 / np.arange(2, others.size + 2) ** 0.9
    ids = np.concatenate([[1], others])
    weights = np.concatenate([[weights.sum() * 0.45], weights])
    return ids, weights / weights.sum()


def image_record(image_id: int, rng: np.random.Generator) -> dict:
    """An image entry with the fields and value lengths of COCO's."""
    width, height = (640, 480) if rng.random() < 0.6 else (int(rng.integers(300, 640)), int(rng.integers(300, 640)))
    return {
        "license": int(rng.integers(1, 9)),
        "file_name": f"COCO_train2014_{image_id:012d}.jpg",
        "coco_url": f"http://images.cocodataset.org/train2014/COCO_train2014_{image_id:012d}.jpg",
        "height": height,
        "width": width,
        "date_captured": f"2013-11-{int(rng.integers(10, 29))} "
        f"0{int(rng.integers(0, 9))}:2{int(rng.integers(0, 9))}:45",
        "flickr_url": f"http://farm{int(rng.integers(1, 9))}.staticflickr.com/{int(rng.integers(1000, 9999))}/"
        f"{int(rng.integers(10**9, 10**10))}_{int(rng.integers(10**9, 10**10)):x}_z.jpg",
        "id": image_id,
    }


def object_categories(rng: np.random.Generator, ids: np.ndarray, weights: np.ndarray) -> list[int]:
    """Classes of one image's objects: about 7.3 objects over about 2.9 classes, as in COCO."""
    if rng.random() < 0.0085:
        return []
    n = 1 + int(rng.negative_binomial(1.2, 1.2 / (1.2 + 6.45)))
    k = min(n, 1 + int(rng.poisson(1.9)), ids.size)
    chosen = rng.choice(ids, size=k, replace=False, p=weights)
    shares = rng.dirichlet(np.ones(k) * 0.7)
    counts = 1 + rng.multinomial(n - k, shares)
    return np.repeat(chosen, counts).tolist()


def crowd_rle(x: float, y: float, bw: float, bh: float, height: int, width: int,
              rng: np.random.Generator) -> dict:
    """A valid uncompressed crowd RLE inside the box: one run of ones per column (counts sum to h × w)."""
    x0, x1 = int(x), min(width, int(np.ceil(x + bw)))
    y0, y1 = int(y), min(height, int(np.ceil(y + bh)))
    mask = np.zeros((height, width), dtype=bool)
    for col in range(x0, x1):
        top, bottom = sorted(rng.integers(y0, y1 + 1, size=2))
        mask[top : max(bottom, top + 1), col] = True
    flat = mask.ravel(order="F")  # COCO runs go down the columns
    changes = np.flatnonzero(flat[1:] != flat[:-1]) + 1
    bounds = np.concatenate([[0], changes, [flat.size]])
    counts = np.diff(bounds).tolist()
    if flat[0]:
        counts = [0, *counts]
    return {"counts": counts, "size": [height, width]}


def annotation_record(ann_id: int, image: dict, category: int, rng: np.random.Generator, points: float) -> dict:
    """An object with a polygon mask of about ``points`` vertices (or, for about 1 %, a crowd RLE)."""
    w, h = image["width"], image["height"]
    bw, bh = float(rng.uniform(5, w / 2)), float(rng.uniform(5, h / 2))
    x, y = float(rng.uniform(0, w - bw)), float(rng.uniform(0, h - bh))
    crowd = rng.random() < 0.01
    if crowd:
        segmentation: object = crowd_rle(x, y, bw, bh, h, w, rng)
    else:
        polygons = []
        for _ in range(1 + int(rng.random() < 0.12) + int(rng.random() < 0.05)):
            n = 3 + int(rng.poisson(points - 3))
            xy = np.column_stack([rng.uniform(x, x + bw, n), rng.uniform(y, y + bh, n)])
            polygons.append(np.round(xy.ravel(), 2).tolist())
        segmentation = polygons
    return {
        "segmentation": segmentation,
        "area": round(bw * bh * float(rng.uniform(0.4, 0.8)), 5),
        "iscrowd": int(crowd),
        "image_id": image["id"],
        "bbox": [round(x, 2), round(y, 2), round(bw, 2), round(bh, 2)],
        "category_id": int(category),
        "id": ann_id,
    }


def check_masks(path: Path) -> None:
    """Check every mask of an instances file with the annotation importer's mask validator."""
    data = load_json(path)
    sizes = {image["id"]: (image["height"], image["width"]) for image in data["images"]}
    for index, ann in enumerate(tqdm(data["annotations"], desc="checking masks", unit="obj")):
        try:
            display_polygons(ann["segmentation"], *sizes[ann["image_id"]])
        except MaskError as exc:
            raise SystemExit(f"{path}: annotations[{index}].segmentation: {exc}") from None


def generate_instances(path: Path, images: int, points: float, seed: int = 0) -> None:
    """Write a synthetic COCO instances file, streamed in chunks, formatted like COCO's (", " and ": "),
    and check its masks before it takes its place."""
    rng = np.random.default_rng(seed)
    ids, weights = class_weights(rng)
    image_ids = np.sort(rng.choice(np.arange(1, 581_930), size=images, replace=False))
    tmp = path.with_suffix(".partial")
    with open(tmp, "w") as f:
        f.write('{"info": {"description": "synthetic COCO train2014-sized instances", "version": "1.0", '
                '"year": 2014}, "images": [')
        records = [image_record(int(i), rng) for i in image_ids]
        f.write(", ".join(json.dumps(r) for r in records))
        licences = [{"url": "", "id": i, "name": f"licence {i}"} for i in range(1, 9)]
        f.write('], "licenses": [' + ", ".join(json.dumps(licence) for licence in licences))
        f.write('], "annotations": [')
        ann_id, first = 1, True
        for start in tqdm(range(0, images, 2000), desc="generating objects", unit="chunk"):
            chunk = []
            for image in records[start : start + 2000]:
                for category in object_categories(rng, ids, weights):
                    chunk.append(json.dumps(annotation_record(ann_id, image, category, rng, points)))
                    ann_id += 1
            if chunk:
                f.write(("" if first else ", ") + ", ".join(chunk))
                first = False
        f.write('], "categories": ' + json.dumps(list(coco_categories())) + "}")
    check_masks(tmp)
    os.replace(tmp, path)


def measure(command: list[str], env: dict[str, str] | None = None) -> tuple[float, float, float]:
    """Wall seconds, CPU seconds (user + system, all threads) and peak resident memory (MiB) of one subprocess
    (``env`` added to this process's environment)."""
    start = time.perf_counter()
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            env={**os.environ, **(env or {})})
    _, status, usage = os.wait4(proc.pid, 0)
    seconds = time.perf_counter() - start
    stderr = proc.stderr.read().decode() if proc.stderr else ""
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"command failed: {' '.join(command)}\n{stderr}")
    return seconds, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "cocotasks-bench")
    parser.add_argument("--images", type=int, default=TRAIN2014_IMAGES)
    parser.add_argument("--kinds", default=",".join(POLYGON_POINTS), help="fixtures to run, of: "
                        + ", ".join(f"{k} ({v:.0f} points per polygon)" for k, v in POLYGON_POINTS.items()))
    parser.add_argument("--against", metavar="REV", help="also time revision REV's `cocotasks sample`, in turn")
    parser.add_argument("--rounds", type=int, default=1, help="rounds per fixture (order reversed every other)")
    args = parser.parse_args()

    args.cache.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"this tree": None, **({args.against: revision_tree(args.against, Path(tmp))} if args.against else {})}
        for kind in args.kinds.split(","):
            instances = args.cache / f"instances_synthetic_{args.images}_{kind}_v{GENERATOR_VERSION}.json"
            if not instances.exists():
                generate_instances(instances, args.images, POLYGON_POINTS[kind])
            print(f"{kind} instances file: {instances} ({instances.stat().st_size / 1e6:.0f} MB)")
            runs: dict[str, list[tuple[float, float, float]]] = {"pycocotools": [], **{name: [] for name in trees}}
            for round_ in range(args.rounds):
                for name in list(runs) if round_ % 2 == 0 else list(runs)[::-1]:
                    runs[name].append(sample_run(name, trees.get(name), instances))
            report(kind, {name: np.mean(values, axis=0) for name, values in runs.items()}, args.against)


def sample_run(name: str, site: Path | None, instances: Path) -> tuple[float, float, float]:
    """Wall s, CPU s and peak MiB of pycocotools' load (``name`` pycocotools) or of one tree's
    ``cocotasks sample`` (this tree's, or the revision exported under ``site``)."""
    if name == "pycocotools":
        return measure([sys.executable, "-c", "import sys; from pycocotools.coco import COCO; COCO(sys.argv[1])",
                        str(instances)])
    out = Path(tempfile.mkdtemp(prefix="bench-sample-"))
    figures = measure([sys.executable, "-c", "from cocotasks.cli import main; main()", "sample", "--instances",
                       str(instances), "--split", "train", "--per-task", "3600", "--seed", "0", "--out", str(out)],
                      {"PYTHONPATH": str(site)} if site else {})
    lists = len(list(out.glob("imgIds_task_*_train.txt")))
    shutil.rmtree(out)
    if lists != 14:
        raise SystemExit(f"{name}: `cocotasks sample` wrote {lists} lists, not 14")
    return figures


def report(kind: str, means: dict[str, np.ndarray], against: str | None) -> None:
    """Each run's mean against pycocotools' load, and the revision's against this tree."""
    base_s, base_cpu, base_mb = means.pop("pycocotools")
    print(f"[{kind}] pycocotools COCO(file) load : {base_s:7.2f} s  peak {base_mb:7.0f} MiB")
    for name, (ours_s, ours_cpu, ours_mb) in means.items():
        print(f"[{kind}] {name}: cocotasks sample (14 x 3600): {ours_s:7.2f} s  peak {ours_mb:7.0f} MiB")
        print(f"[{kind}] {name}: time ratio   {ours_s / base_s:.2f}  (target <= {TIME_TARGET})")
        print(f"[{kind}] {name}: memory ratio {ours_mb / base_mb:.2f}  (target <= 2.0)")
        print(f"[{kind}] {name}: cpu ratio    {ours_cpu / base_cpu:.2f}  ({ours_cpu:.2f} s / {base_cpu:.2f} s, "
              "less sensitive than wall time to the load of a shared machine)")
    if against:
        (ours_s, ours_cpu, _), (rev_s, rev_cpu, _) = means["this tree"], means[against]
        print(f"[{kind}] this tree / {against}: wall {ours_s / rev_s:.2f}, CPU {ours_cpu / rev_cpu:.2f}")


if __name__ == "__main__":
    main()
