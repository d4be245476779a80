"""Cost of the benchmark's saved-model check (its ``run`` record read with the tensors mapped, not read).

    python benchmarks/bench_saved_model.py [--megabytes 200] [--repeats 10]

Writes a checkpoint of the given size to a temporary folder and times, interleaved, a full
:func:`load_checkpoint` against the mapped read the check uses (CPU seconds, which a busy machine
does not inflate as much as wall time).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import torch

from cocotasks.model.checkpoints import load_checkpoint
from cocotasks.model.ggnn_estimator import STATE_FORMAT


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--megabytes", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "checkpoint_epoch3.pt"
        weights = {"w": torch.zeros(args.megabytes, 2 ** 18)}  # a row of 2**18 float32 is 1 MiB
        torch.save({"format": STATE_FORMAT, "run": {"fingerprint": "x"}, "network": weights}, path)
        spent = {False: 0.0, True: 0.0}
        for _ in range(args.repeats):
            for mmap in spent:
                start = time.process_time()
                load_checkpoint(path, mmap=mmap)["run"]
                spent[mmap] += time.process_time() - start
        full, mapped = (spent[m] / args.repeats for m in (False, True))
        print(f"checkpoint {path.stat().st_size / 2 ** 20:.0f} MiB: full load {full * 1000:.1f} ms CPU, "
              f"mapped (the check) {mapped * 1000:.1f} ms CPU, {full / mapped:.0f}x less")


if __name__ == "__main__":
    main()
