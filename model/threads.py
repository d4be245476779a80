"""CPU threading for the model commands, set before torch loads (this module does not import it)."""

from __future__ import annotations

from cocotasks.openmp_wait import set_openmp_wait_policy


def configure_threads(threads: int | None) -> str:
    """Choose how idle OpenMP threads wait (:mod:`cocotasks.openmp_wait`), and optionally fix torch's
    thread count; returns the wait policy (``spin``, ``sleep`` or ``environment``).

    The wait policy is read when torch loads, so call this first. On a busy machine ``threads = 1``
    is often fastest: measured here, an epoch with 2 spinning threads on a busy 2-core machine took
    18× longer than with 1 thread, and as long as 1 thread once they sleep.
    """
    policy = set_openmp_wait_policy()
    if threads:
        import torch

        torch.set_num_threads(threads)
    return policy
