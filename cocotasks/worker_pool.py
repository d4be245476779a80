"""Forked worker processes: independent jobs that share what this process has loaded run side by side."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import TypeVar

from tqdm.auto import tqdm

T = TypeVar("T")
R = TypeVar("R")

_MAPPED: list = []  # in a worker process of forked_map: the function and the jobs it was forked with


def cores() -> int:
    """The CPU cores this process may run on."""
    return len(os.sched_getaffinity(0))


def can_fork() -> bool:
    """Whether worker processes can be forked here (they then share this process's memory, copy on write)."""
    return "fork" in multiprocessing.get_all_start_methods()


def forked_pool(workers: int, initializer: Callable[..., object] | None = None,
                initargs: tuple = ()) -> ProcessPoolExecutor:
    """A pool of ``workers`` processes forked from this one (``initializer(*initargs)`` runs in each, its
    arguments inherited, not pickled); submitted jobs start in the order submitted."""
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork"), initializer=initializer,
                               initargs=initargs)


def _inherit(function: Callable, jobs: Sequence) -> None:
    _MAPPED[:] = [function, jobs]


def _call(index: int) -> object:
    function, jobs = _MAPPED
    return function(jobs[index])


def forked_map(function: Callable[[T], R], jobs: Sequence[T], workers: int | None = None,
               bar: tqdm | None = None) -> list[R]:
    """``[function(job) for job in jobs]``, run in up to ``workers`` forked processes (default: one per core)
    that start the jobs in the order given. The workers inherit the function and the jobs (a closure over
    loaded data is not copied); only the results travel back. In this process when there is one job, one
    worker or no fork. ``bar`` advances by one for each result, in order."""
    workers = min(workers or cores(), len(jobs))
    if workers <= 1 or not can_fork():
        return list(_counted(map(function, jobs), bar))
    with forked_pool(workers, _inherit, (function, jobs)) as pool:
        return list(_counted(pool.map(_call, range(len(jobs))), bar))


def _counted(results: Iterable[R], bar: tqdm | None) -> Iterator[R]:
    for result in results:
        if bar is not None:
            bar.update()
        yield result
