"""How torch's idle OpenMP threads wait between operations, chosen before torch loads.

A GGNN step is hundreds of small operations; between two of them an idle thread either spins or
sleeps. Measured on a 2-core machine (``benchmarks/bench_model.py speed``): on an idle machine a
short spin halves the epoch (10.9 s against 21.8 s sleeping, since waking a sleeping thread costs
more than most operations), while on a busy one a spin of 20,000 made steps 2–5× slower than sleeping,
because the spinning thread takes the core from the thread it waits for. So threads spin briefly
when the machine is idle as the command starts, and sleep otherwise. "Idle" is read from the kernel's
count of runnable tasks at that moment (``procs_running`` in ``/proc/stat``, a few samples, less this
process's own running threads), not from the one-minute load average, which stays high for a minute
after another job ends (measured: an epoch right after a benchmark took 24.0 s sleeping, against
13.4 s spinning 50 s later); without ``/proc/stat`` the load average decides. Either way the
arithmetic, and so every result, is the same. A policy set in the environment (``OMP_WAIT_POLICY``
or ``GOMP_SPINCOUNT``) is kept.
"""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path

SPIN_COUNT = 20_000  # libgomp spin iterations before sleeping: enough to bridge the gap between two ops
IDLE_LOAD = 0.5  # other runnable tasks (or load average) per usable core below which the machine is idle
PROC_STAT = Path("/proc/stat")
PROC_SELF_TASKS = Path("/proc/self/task")
SAMPLES = 5  # reads of the runnable count, SAMPLE_GAP_S apart
SAMPLE_GAP_S = 0.001


def runnable_others() -> float | None:
    """Mean number of runnable tasks of other processes over a few reads of ``/proc/stat``; None without it.

    This process's own running threads are left out (numpy's BLAS threads spin for a while after import).
    """
    counts = []
    for k in range(SAMPLES):
        if k:
            time.sleep(SAMPLE_GAP_S)
        try:
            lines = PROC_STAT.read_text().splitlines()
            running = next(int(line.split()[1]) for line in lines if line.startswith("procs_running "))
        except (OSError, ValueError, IndexError, StopIteration):
            return None
        counts.append(max(running - own_running_threads(), 0))
    return sum(counts) / len(counts)


def own_running_threads() -> int:
    """This process's threads in state R (running or runnable), at least 1: the one asking."""
    states = []
    for stat in PROC_SELF_TASKS.glob("*/stat"):
        with contextlib.suppress(OSError, IndexError):
            states.append(stat.read_text().rsplit(")", 1)[1].split()[0])
    return max(states.count("R"), 1)


def machine_is_idle() -> bool:
    """Whether fewer than :data:`IDLE_LOAD` other tasks per usable core want a CPU now (else: the load average)."""
    others = runnable_others()
    busy = os.getloadavg()[0] if others is None else others
    return busy < IDLE_LOAD * len(os.sched_getaffinity(0))


def set_openmp_wait_policy() -> str:
    """Set the wait policy for this process (idle machine: a short spin; busy: sleep) and return it."""
    if "OMP_WAIT_POLICY" in os.environ or "GOMP_SPINCOUNT" in os.environ:
        return "environment"
    os.environ["OMP_WAIT_POLICY"] = "PASSIVE"
    if machine_is_idle():
        os.environ["GOMP_SPINCOUNT"] = str(SPIN_COUNT)
        return "spin"
    return "sleep"
