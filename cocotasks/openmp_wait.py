"""How torch's idle OpenMP threads wait between operations, chosen before torch loads.

A GGNN step is hundreds of small operations; between two of them an idle thread either spins or
sleeps. Measured on a 2-core machine (``benchmarks/bench_model.py speed``): on an idle machine a
short spin halves the epoch (10.9 s against 21.8 s sleeping, since waking a sleeping thread costs
more than most operations), while on a busy one a spin of 20,000 made steps 2–5× slower than sleeping,
because the spinning thread takes the core from the thread it waits for. So threads spin briefly
when the machine was idle when the command started, and sleep otherwise. Either way the arithmetic,
and so every result, is the same. A policy set in the environment (``OMP_WAIT_POLICY`` or
``GOMP_SPINCOUNT``) is kept.
"""

from __future__ import annotations

import os

SPIN_COUNT = 20_000  # libgomp spin iterations before sleeping: enough to bridge the gap between two ops
IDLE_LOAD = 0.5  # load average per usable core below which the machine counts as idle


def machine_is_idle() -> bool:
    """Whether the one-minute load average is below :data:`IDLE_LOAD` per core this process may use."""
    return os.getloadavg()[0] < IDLE_LOAD * len(os.sched_getaffinity(0))


def set_openmp_wait_policy() -> str:
    """Set the wait policy for this process (idle machine: a short spin; busy: sleep) and return it."""
    if "OMP_WAIT_POLICY" in os.environ or "GOMP_SPINCOUNT" in os.environ:
        return "environment"
    os.environ["OMP_WAIT_POLICY"] = "PASSIVE"
    if machine_is_idle():
        os.environ["GOMP_SPINCOUNT"] = str(SPIN_COUNT)
        return "spin"
    return "sleep"
