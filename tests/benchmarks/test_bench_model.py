"""The model benchmark's speed run keeps the summary lines that runs are compared by."""

import re
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_model.py"


def test_speed_summary_lines_agree_with_each_other():
    out = subprocess.run([sys.executable, str(BENCH), "speed", "--images", "256", "--dim", "32",
                          "--per-image-images", "32", "--repeats", "2", "--threads", "1"],
                         check=True, capture_output=True, text=True).stdout
    batched = float(re.search(r"batched \(32 images/step\): ([0-9.]+) s per epoch .*each epoch ([0-9., ]+) s", out)[1])
    per_image = float(re.search(r"one image per step: ([0-9.]+) s per epoch", out)[1])
    speed_up = float(re.search(r"speed-up ([0-9.]+)x \(target >= 20x\)", out)[1])
    assert abs(speed_up - per_image / batched) <= 0.05 * speed_up + 0.1
    gemm, step, gemm_one, step_one, rest, bound = map(float, re.search(
        r"matrix products: ([0-9.]+) ms of a ([0-9.]+) ms batched step, ([0-9.]+) ms of a ([0-9.]+) ms "
        r"one-image step; .*\(([0-9.]+) ms\) the speed-up would be ([0-9.]+)x at most", out).groups())
    assert 0 < gemm < step and 0 < gemm_one < step_one and abs(rest - (step_one - gemm_one)) <= 0.1
    assert abs(bound - 32 * step_one / (rest + gemm)) <= 0.05 * bound + 0.1
