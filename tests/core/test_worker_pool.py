"""Forked worker processes: jobs run in other processes, in the order given, and return in order."""

from __future__ import annotations

import os
import threading

import pytest

from cocotasks.worker_pool import can_fork, cores, forked_map


@pytest.mark.skipif(not can_fork() or cores() < 2, reason="needs fork and two cores")
def test_jobs_run_in_forked_workers_that_inherit_the_function_and_its_data() -> None:
    lock = threading.Lock()  # cannot be pickled: the workers inherit the closure, it is not sent to them

    def job(n: int) -> tuple[int, int]:
        with lock:
            return n * n, os.getpid()

    results = forked_map(job, [3, 1, 2])
    assert [square for square, _ in results] == [9, 1, 4]
    assert all(pid != os.getpid() for _, pid in results)


def test_one_worker_runs_the_jobs_here() -> None:
    assert forked_map(lambda n: (n + 1, os.getpid()), [1, 2], workers=1) == [(2, os.getpid()), (3, os.getpid())]
