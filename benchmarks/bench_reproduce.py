"""The rates behind docs/reproduce.md's time estimate, measured on this machine's CPU.

    python benchmarks/bench_reproduce.py [--threads N] [--seconds S]

Three figures: ResNet-101 crops/s of feature extraction (forward only, batches of 64 crops of 224 px,
what `cocotasks features` runs), fine-tuning steps/s (one image of 7 crops per step, forward and
backward through ResNet-101 with BatchNorm statistics frozen, the authors' one image per step), and
GGNN training steps/s on cached 2048-d features (one image per step). Random weights: the speed is the
weights file's. Then the work of a full run (crops, steps) and its time at those rates; docs/reproduce.md
turns them into GPU estimates with assumed speed-ups.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch
from torch import nn
from torchvision.models import resnet101

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_model import synthetic_split  # noqa: E402 (a sibling script)

IMAGES = 30_229 + 9_495  # COCO-Tasks train + test images with objects (paper)
TRAIN_IMAGES = 30_229
OBJECTS_PER_IMAGE = 7.3  # COCO 2014's mean objects per image
DETECTIONS_PER_IMAGE = 40  # assumed per test image after score > 0.02 (check-release counts a real file's)
EPOCHS, SEEDS, LEARNED_ROWS = 3, 3, 10  # the paper's epochs, its seeds, the learned rows of Tables 2 and 3


def per_second(step, seconds: float) -> float:
    """Calls of ``step`` per second, after one warm-up call, over at least ``seconds`` (and 2 calls)."""
    step()
    done, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds or done < 2:
        step()
        done += 1
    return done / (time.perf_counter() - start)


def ggnn_steps_per_second(images: int) -> float:
    """One epoch of the proposed GGNN at one image per step on a synthetic split of ``images`` images."""
    from cocotasks.model.ggnn_estimator import GGNNEstimator
    from cocotasks.model.train import TrainConfig

    data = synthetic_split(images, 7.0, 2048)
    start = time.perf_counter()
    GGNNEstimator(training=TrainConfig(epochs=1, learning_rates=(1e-2,), images_per_step=1), seed=0).fit(data)
    return images / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's choice)")
    parser.add_argument("--seconds", type=float, default=20.0, help="time per figure")
    parser.add_argument("--ggnn-images", type=int, default=400, help="images of the timed GGNN epoch")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    backbone = resnet101(weights=None)
    backbone.fc = nn.Identity()
    backbone.eval()  # BatchNorm statistics frozen, as in the authors' fine-tuning
    with torch.inference_mode():
        batch = torch.randn(64, 3, 224, 224)
        crops_s = 64 * per_second(lambda: backbone(batch), args.seconds)
    optimiser = torch.optim.SGD(backbone.parameters(), lr=1e-3)
    image = torch.randn(7, 3, 224, 224)

    def finetune_step() -> None:
        optimiser.zero_grad()
        backbone(image).square().mean().backward()
        optimiser.step()

    finetune_s = per_second(finetune_step, args.seconds)
    ggnn_s = ggnn_steps_per_second(args.ggnn_images)
    print(f"torch threads {torch.get_num_threads()}")
    print(f"features:    {crops_s:8.2f} crops/s  (ResNet-101 forward, 224 px, batches of 64)")
    print(f"fine-tuning: {finetune_s:8.3f} steps/s (one image of 7 crops, forward + backward)")
    print(f"GGNN:        {ggnn_s:8.1f} steps/s (one image per step, cached 2048-d features)")
    crops = IMAGES * OBJECTS_PER_IMAGE + 2 * 9_495 * DETECTIONS_PER_IMAGE
    steps = TRAIN_IMAGES * EPOCHS
    work = {"features (objects + 2 detection sets)": (crops, "crops", crops_s),
            "one learned row, one seed, on features": (steps, "steps", ggnn_s),
            f"{LEARNED_ROWS} learned rows x {SEEDS} seeds on features": (LEARNED_ROWS * SEEDS * steps, "steps", ggnn_s),
            "one fine-tuned row, one seed": (steps, "steps", finetune_s)}
    for name, (amount, unit, rate) in work.items():
        print(f"{name}: {amount:,.0f} {unit}, {amount / rate / 3600:,.1f} h on this CPU")

if __name__ == "__main__":
    main()
