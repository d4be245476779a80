"""CPU threading for the model commands, set before torch loads (this module does not import it)."""

from __future__ import annotations

import os


def configure_threads(threads: int | None) -> None:
    """Let idle OpenMP threads sleep rather than spin, and optionally fix torch's thread count.

    Spinning threads fight other jobs for shared cores: measured here, an epoch with 2 threads on a
    busy 2-core machine took 18× longer than with 1 thread, and as long as 1 thread once they sleep.
    ``OMP_WAIT_POLICY`` is read when torch loads, so call this first; a value already set is kept.
    """
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    if threads:
        import torch

        torch.set_num_threads(threads)
