"""Benchmarks of the GGNN model (issue 7): training speed, feature extraction speed, quality.

    python benchmarks/bench_model.py speed      # epoch on 30,000 synthetic images: batched (median of 3) vs 1/step
    python benchmarks/bench_model.py speed --against main   # the same, this tree and main's in turn, ABBA
    python benchmarks/bench_model.py context    # epoch of the scene transformer against the GGNN's, same split (ABBA)
    python benchmarks/bench_model.py features   # crops/s of `cocotasks features` vs the bare backbone
    python benchmarks/bench_model.py quality    # demo world, 3 seeds: GGNN vs classifier, weighted aggregation

Each prints its figures and the ratio the issue asks for, measured in one run.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np

from cocotasks.model.threads import configure_threads
from cocotasks.openmp_wait import runnable_others

TASKS = tuple(range(1, 15))
EPOCH_TARGET_S = 12  # issue 16: batched epoch, and its speed-up over one image per step
SPEED_UP_TARGET = 20
CONTEXT_RATIO_TARGET = 1.5  # issue 27: a scene-transformer epoch costs at most 1.5x the GGNN's


def synthetic_split(n_images: int, objects_per_image: float, dim: int, seed: int = 0):
    """A COCO-Tasks-sized training split (SplitData) with random features (objects' and whole images'), classes,
    labels, task lists."""
    from cocotasks.split import SplitData

    rng = np.random.default_rng(seed)
    counts = np.clip(rng.poisson(objects_per_image - 1, n_images) + 1, 1, 90)
    n = int(counts.sum())
    image_index = np.repeat(np.arange(n_images), counts)
    in_task = rng.random((n_images, len(TASKS))) < 3600 / 30_000 * 2
    in_task[np.arange(n_images), rng.integers(0, len(TASKS), n_images)] = True
    member = in_task[image_index]
    return SplitData(
        tasks=TASKS, image_ids=np.arange(n_images), image_sizes=np.full((n_images, 2), 640.0), image_paths=None,
        image_index=image_index, object_ids=np.arange(n), class_ids=rng.integers(1, 91, n),
        boxes_xywh=np.zeros((n, 4)), boxes=rng.random((n, 4), dtype=np.float32), scores=np.ones(n, np.float32),
        labels=((rng.random((n, len(TASKS))) < 0.15) & member).astype(np.float32), member=member,
        feature_rows=np.arange(n), features=rng.standard_normal((n, dim), dtype=np.float32), source="gt",
        image_features=rng.standard_normal((n_images, dim), dtype=np.float32), image_feature_rows=np.arange(n_images))


def bench_speed(args: argparse.Namespace) -> None:
    """One epoch of the proposed model, batched, against the authors' one image per step."""
    import torch

    from cocotasks.model.ggnn_estimator import GGNNEstimator
    from cocotasks.model.train import TrainConfig

    data = synthetic_split(args.images, 7.0, args.dim)
    print(f"train split: {data.n_images} images, {data.n_objects} objects, {len(TASKS)} tasks, "
          f"{args.dim}-d features; torch threads {torch.get_num_threads()}, idle OpenMP threads "
          f"{args.openmp_wait} (OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY')}, "
          f"GOMP_SPINCOUNT={os.environ.get('GOMP_SPINCOUNT')}; load average {os.getloadavg()[0]:.1f}, "
          f"other runnable tasks {runnable_others()})")
    one_epoch = TrainConfig(epochs=1, learning_rates=(1e-2,), images_per_step=args.images_per_step)
    walls, cpus = [], []
    for _ in range(args.repeats):
        start, cpu = time.perf_counter(), time.process_time()
        GGNNEstimator(training=one_epoch, seed=0).fit(data)
        walls.append(time.perf_counter() - start)
        cpus.append(time.process_time() - cpu)
    batched = float(np.median(walls))
    each = f"; each epoch {', '.join(f'{w:.1f}' for w in walls)} s" if args.repeats > 1 else ""
    print(f"batched ({args.images_per_step} images/step): {batched:.1f} s per epoch "
          f"({float(np.median(cpus)):.1f} s CPU{each})")
    subset = data.select_images(np.arange(data.n_images) < args.per_image_images)
    start, cpu = time.perf_counter(), time.process_time()
    GGNNEstimator(training=replace(one_epoch, images_per_step=1), seed=0).fit(subset)
    scale = data.n_images / subset.n_images
    per_image = (time.perf_counter() - start) * scale
    print(f"one image per step: {per_image:.1f} s per epoch (timed on {subset.n_images} images, scaled; "
          f"{(time.process_time() - cpu) * scale:.1f} s CPU)")
    print(f"speed-up {per_image / batched:.1f}x (target >= {SPEED_UP_TARGET}x); "
          f"batched epoch target <= {EPOCH_TARGET_S} s")
    step_one = per_image / data.n_images * 1e3
    gemm_batched = matmul_ms_per_step(data, one_epoch, 2048)
    gemm_one = matmul_ms_per_step(data, replace(one_epoch, images_per_step=1), 300)
    rest_one = step_one - gemm_one
    bound = args.images_per_step * step_one / (rest_one + gemm_batched)
    print(f"matrix products: {gemm_batched:.1f} ms of a {batched / data.n_images * args.images_per_step * 1e3:.1f} ms "
          f"batched step, {gemm_one:.2f} ms of a {step_one:.2f} ms one-image step; a batched step runs the "
          f"same operations, so if its rest cost no more than one image's ({rest_one:.1f} ms) the speed-up "
          f"would be {bound:.1f}x at most")


def bench_context(args: argparse.Namespace) -> None:
    """One training epoch of the scene transformer against the proposed GGNN's, alternately (ABBA), same features."""
    from cocotasks.model.ggnn_estimator import GGNNEstimator
    from cocotasks.model.presets import preset

    data = synthetic_split(args.images, 7.0, args.dim)
    one_epoch = {name: replace(preset(name)[1], epochs=1, learning_rates=(1e-2,), images_per_step=args.images_per_step)
                 for name in ("proposed", "scene-transformer")}
    print(f"train split: {data.n_images} images, {data.n_objects} objects, {args.dim}-d features, "
          f"{args.images_per_step} images per step; load average {os.getloadavg()[0]:.1f}")
    walls: dict[str, list[float]] = {name: [] for name in one_epoch}
    for round_ in range(args.repeats):
        for name in list(one_epoch) if round_ % 2 == 0 else list(one_epoch)[::-1]:
            start = time.perf_counter()
            GGNNEstimator(model=preset(name)[0], training=one_epoch[name], seed=0).fit(data)
            walls[name].append(time.perf_counter() - start)
    for name, values in walls.items():
        print(f"{name}: {np.median(values):.1f} s per epoch (each {', '.join(f'{w:.1f}' for w in values)} s)")
    ratio = np.median(walls["scene-transformer"]) / np.median(walls["proposed"])
    print(f"scene transformer / GGNN: {ratio:.2f}x per epoch (target <= {CONTEXT_RATIO_TARGET}x)")


def matmul_ms_per_step(data, training, images: int) -> float:
    """Milliseconds per step spent in matrix products, training on the first ``images`` images."""
    import torch
    from torch.utils._python_dispatch import TorchDispatchMode

    from cocotasks.model.ggnn_estimator import GGNNEstimator

    products = {torch.ops.aten.mm, torch.ops.aten.addmm, torch.ops.aten.bmm}

    class MatmulClock(TorchDispatchMode):
        seconds = 0.0

        def __torch_dispatch__(self, func, types, args=(), kwargs=None):
            if func.overloadpacket not in products:
                return func(*args, **(kwargs or {}))
            start = time.perf_counter()
            out = func(*args, **(kwargs or {}))
            MatmulClock.seconds += time.perf_counter() - start
            return out

    subset = data.select_images(np.arange(data.n_images) < images)
    with MatmulClock():
        GGNNEstimator(training=training, seed=0).fit(subset)
    return MatmulClock.seconds * 1e3 / -(-subset.n_images // training.images_per_step)


OPENMP_WAIT_VARIABLES = ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")
SUMMARY = re.compile(r"batched .*: ([0-9.]+) s per epoch|one image per step: ([0-9.]+) s per epoch")


def revision_tree(rev: str, root: Path) -> Path:
    """Revision ``rev`` of this repository exported under ``root``, importable as ``cocotasks`` from ``root/site``."""
    repo = Path(__file__).resolve().parents[1]
    tree, site = root / "tree", root / "site"
    tree.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(repo), "archive", rev], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
    package_dirs = tomllib.loads((tree / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    for package, folder in sorted(package_dirs.items()):
        shutil.copytree(tree / folder, site.joinpath(*package.split(".")), dirs_exist_ok=True)
    return site


def speed_run(bench: Path, site: Path | None, args: argparse.Namespace) -> tuple[float, float, float]:
    """``bench speed`` in a fresh process (on the code under ``site``, or this tree's): its two epoch
    figures and the CPU seconds of the whole process."""
    env = {k: v for k, v in os.environ.items() if args.openmp_wait == "environment" or k not in OPENMP_WAIT_VARIABLES}
    env.update({"PYTHONPATH": str(site)} if site else {})  # each run chooses its own wait policy, unless the user did
    command = [sys.executable, str(bench), "speed", "--images", str(args.images), "--dim", str(args.dim),
               "--images-per-step", str(args.images_per_step), "--per-image-images", str(args.per_image_images)]
    if "--repeats" in bench.read_text():  # older revisions time one batched epoch
        command += ["--repeats", str(args.repeats)]
    if args.threads:
        command += ["--threads", str(args.threads)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    output = subprocess.run(command, env=env, check=True, capture_output=True, text=True).stdout
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    print("    " + output.strip().replace("\n", "\n    "), flush=True)
    found = [float(a or b) for a, b in SUMMARY.findall(output)]
    return found[0], found[1], after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime


def bench_speed_against(args: argparse.Namespace) -> None:
    """This tree's speed benchmark and revision ``args.against``'s, in turn (ABBA), each in its own process."""
    with tempfile.TemporaryDirectory() as tmp:
        site = revision_tree(args.against, Path(tmp))
        trees = {"this tree": (Path(__file__), None), args.against: (site.parent / "tree" / "benchmarks" /
                                                                     Path(__file__).name, site)}
        runs: dict[str, list[tuple[float, float, float]]] = {name: [] for name in trees}
        for round_ in range(args.rounds):
            for name in list(trees) if round_ % 2 == 0 else list(trees)[::-1]:
                print(f"{name}, round {round_ + 1}: (load average {os.getloadavg()[0]:.1f})", flush=True)
                runs[name].append(speed_run(*trees[name], args))
    means = {name: np.mean(values, axis=0) for name, values in runs.items()}
    for name, (batched, per_image, cpu) in means.items():
        print(f"{name}: batched {batched:.1f} s per epoch, one image per step {per_image:.1f} s per epoch, "
              f"speed-up {per_image / batched:.1f}x; {cpu:.1f} s CPU per run (mean of {args.rounds})")
    wall, cpu = (means[args.against][k] / means["this tree"][k] for k in (0, 2))
    print(f"{args.against} / this tree: batched epoch {wall:.2f}, CPU of the whole run {cpu:.2f}")


def bench_features(args: argparse.Namespace) -> None:
    """Crops per second through `extract_features` against the bare backbone on random tensors."""
    import torch

    from cocotasks.demo.world import generate_world
    from cocotasks.io.feature_file import FeatureCache
    from cocotasks.model.backbones import load_backbone
    from cocotasks.model.crops import normalise
    from cocotasks.model.features import extract_features
    from cocotasks.weights import DEFAULT_WEIGHTS, weights_available

    pretrained = weights_available()
    with tempfile.TemporaryDirectory() as tmp:
        world = generate_world(Path(tmp) / "world", images=args.feature_images, seed=0, progress=False)
        start = time.perf_counter()
        extract_features(world / "annotations", world / "images", DEFAULT_WEIGHTS, Path(tmp) / "f.h5",
                         crop_size=args.crop_size, batch_size=args.batch_size, workers=args.workers,
                         pretrained=pretrained, progress=False)
        elapsed = time.perf_counter() - start
        crops = len(FeatureCache(Path(tmp) / "f.h5").object_ids)
    backbone = load_backbone(DEFAULT_WEIGHTS, pretrained)
    module = backbone.module.eval()
    batch = torch.randint(0, 256, (args.batch_size, 3, args.crop_size, args.crop_size), dtype=torch.uint8)
    with torch.inference_mode():
        module(normalise(batch, backbone.mean, backbone.std))
        start = time.perf_counter()
        done = 0
        while done < crops:
            module(normalise(batch, backbone.mean, backbone.std))
            done += args.batch_size
        bare = done / (time.perf_counter() - start)
    pipeline = crops / elapsed
    print(f"mobilenet_v2 ({'ImageNet' if pretrained else 'random'} weights), {args.crop_size}px crops, batch "
          f"{args.batch_size}, {args.workers} workers, torch threads {torch.get_num_threads()}")
    print(f"cocotasks features: {crops} crops in {elapsed:.1f} s = {pipeline:.1f} crops/s (incl. start-up)")
    print(f"bare backbone on random tensors: {bare:.1f} crops/s")
    print(f"ratio {pipeline / bare:.2f} (target >= 0.8)")


def bench_quality(args: argparse.Namespace) -> None:
    """Demo world over seeds: mAP of GGNN rows against the joint classifier with class input."""
    from cocotasks.baselines.tables import seed_spread
    from cocotasks.demo.world import generate_world
    from cocotasks.evaluate import evaluate_task
    from cocotasks.io.jsonio import load_json
    from cocotasks.model.features import extract_features
    from cocotasks.model.ggnn_estimator import GGNNEstimator
    from cocotasks.model.presets import TABLE_ROWS, preset
    from cocotasks.split import load_split
    from cocotasks.weights import DEFAULT_WEIGHTS, weights_available

    rows = ["joint-classifier-class", "joint-ggnn-class", "weighted-aggregation", "proposed", "proposed-fusion"]
    root = Path(args.work)
    world = root / "world"
    if not (world / "annotations").is_dir():
        generate_world(world, images=args.quality_images, seed=0, progress=True)
    features = root / f"features_{args.crop_size}.h5"
    extract_features(world / "annotations", world / "images", DEFAULT_WEIGHTS, features,
                     detections=world / "detections_test.json", crop_size=args.crop_size, workers=args.workers,
                     pretrained=weights_available())
    train = load_split(world / "annotations", "train", features=features)
    tests = {"gt": load_split(world / "annotations", "test", features=features),
             "det": load_split(world / "annotations", "test", features=features,
                               detections=world / "detections_test.json")}
    truth = {t: load_json(world / "annotations" / f"task_{t}_test.json") for t in train.tasks}
    print(f"demo world: {train.n_images} train / {tests['gt'].n_images} test images, {args.epochs} epochs, "
          f"images_per_step {args.images_per_step}, seeds {args.seeds}, {features.name}")
    scores: dict[tuple[str, str], list[float]] = {}
    for name in rows:
        model, training = preset(name)
        training = replace(training, images_per_step=args.images_per_step)
        if args.epochs != training.epochs:
            rates = (1e-2,) * (args.epochs - 2) + (1e-3, 1e-4)
            training = replace(training, epochs=args.epochs, learning_rates=rates)
        for seed in range(args.seeds):
            est = GGNNEstimator(model=model, training=training, seed=seed).fit(train)
            for setting, data in tests.items():
                results = est.predict_results(data)
                aps = [evaluate_task(truth[t], results[t]) for t in data.tasks]
                scores.setdefault((name, setting), []).append(float(np.mean([a for a in aps if a is not None])))
    print(f"{'row':32s} {'gt boxes':>16s} {'detections':>16s}")
    for name in rows:
        cells = ["{:.3f} ± {:.3f}".format(*seed_spread(scores[(name, s)])) for s in ("gt", "det")]
        print(f"{TABLE_ROWS[name]:32s} {cells[0]:>16s} {cells[1]:>16s}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("what", choices=["speed", "context", "features", "quality"])
    parser.add_argument("--images", type=int, default=30_000, help="speed: training images")
    parser.add_argument("--dim", type=int, default=2048, help="speed: feature dimension (ResNet-101: 2048)")
    parser.add_argument("--images-per-step", type=int, default=32)
    parser.add_argument("--per-image-images", type=int, default=3000, help="speed: images timed one per step")
    parser.add_argument("--repeats", type=int, default=3,
                        help="speed: batched epochs timed (the median is reported; the host is noisy)")
    parser.add_argument("--feature-images", type=int, default=100, help="features: demo-world images")
    parser.add_argument("--crop-size", type=int, default=112)
    parser.add_argument("--batch-size", type=int, default=64)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--quality-images", type=int, default=1500)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--epochs", type=int, default=3,
                        help="quality: epochs (more than 3: 1e-2 until the last two, then 1e-3, 1e-4)")
    parser.add_argument("--work", default="/tmp/bench_model", help="quality: folder for the world and features")
    parser.add_argument("--threads", type=int, help="torch threads (default: torch's choice)")
    parser.add_argument("--against", metavar="REV", help="speed: also time git revision REV, in turn with this tree")
    parser.add_argument("--rounds", type=int, default=2, help="speed --against: runs of each (ABBA order)")
    args = parser.parse_args()
    args.openmp_wait = configure_threads(args.threads)
    if args.what == "speed" and args.against:
        bench_speed_against(args)
        return
    {"speed": bench_speed, "context": bench_context, "features": bench_features,
     "quality": bench_quality}[args.what](args)


if __name__ == "__main__":
    main()
