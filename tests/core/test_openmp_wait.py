"""The OpenMP wait policy: a short spin on an idle machine, sleep on a busy one, the user's own kept."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from cocotasks import openmp_wait


@pytest.fixture
def two_cores(monkeypatch: pytest.MonkeyPatch, tmp_path: Path):
    """Two usable cores, no ``/proc/stat`` (so the load average decides) unless a test writes one."""
    for name in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT"):  # absent here, and as before once the test ends
        monkeypatch.setenv(name, "")
        monkeypatch.delenv(name)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    monkeypatch.setattr(openmp_wait, "PROC_STAT", tmp_path / "stat")

    def load(value: float) -> None:
        monkeypatch.setattr(os, "getloadavg", lambda: (value, 0.0, 0.0))
    return load


def test_idle_machine_spins_briefly(two_cores) -> None:
    two_cores(0.9)  # below 0.5 per core on 2 cores
    assert openmp_wait.set_openmp_wait_policy() == "spin"
    assert os.environ["GOMP_SPINCOUNT"] == "20000"
    assert os.environ["OMP_WAIT_POLICY"] == "PASSIVE"


def test_busy_machine_sleeps(two_cores) -> None:
    two_cores(1.0)  # one other busy job on 2 cores
    assert openmp_wait.set_openmp_wait_policy() == "sleep"
    assert os.environ["OMP_WAIT_POLICY"] == "PASSIVE"
    assert "GOMP_SPINCOUNT" not in os.environ


@pytest.mark.parametrize("name", ["OMP_WAIT_POLICY", "GOMP_SPINCOUNT"])
def test_policy_from_the_environment_is_kept(two_cores, monkeypatch: pytest.MonkeyPatch, name: str) -> None:
    two_cores(0.0)
    monkeypatch.setenv(name, "ACTIVE" if name == "OMP_WAIT_POLICY" else "7")
    assert openmp_wait.set_openmp_wait_policy() == "environment"
    assert os.environ.get("GOMP_SPINCOUNT") == (None if name == "OMP_WAIT_POLICY" else "7")
    assert os.environ.get("OMP_WAIT_POLICY") == ("ACTIVE" if name == "OMP_WAIT_POLICY" else None)


def _runnable(path: Path, monkeypatch: pytest.MonkeyPatch, counts: list[int]) -> None:
    """``/proc/stat`` reads giving ``procs_running`` = each of ``counts`` in turn (this process included)."""
    reads = iter(counts)
    text = "cpu  1 2 3 4\nctxt 99\nprocs_running {}\nprocs_blocked 0\n"
    monkeypatch.setattr(Path, "read_text", lambda self: text.format(next(reads)) if self == path else "")


def test_runnable_tasks_now_decide_over_a_lagging_load_average(two_cores, monkeypatch: pytest.MonkeyPatch) -> None:
    two_cores(1.8)  # a job ended seconds ago: the load average is still high
    _runnable(openmp_wait.PROC_STAT, monkeypatch, [1, 1, 2, 1, 1])  # 0.2 others on average
    assert openmp_wait.runnable_others() == pytest.approx(0.2)
    _runnable(openmp_wait.PROC_STAT, monkeypatch, [1, 1, 2, 1, 1])
    assert openmp_wait.set_openmp_wait_policy() == "spin"


def test_a_job_that_just_started_makes_it_sleep(two_cores, monkeypatch: pytest.MonkeyPatch) -> None:
    two_cores(0.0)  # idle for the last minute, but another job runs now
    _runnable(openmp_wait.PROC_STAT, monkeypatch, [2, 2, 2, 2, 2])  # one other runnable task: 0.5 per core
    assert openmp_wait.set_openmp_wait_policy() == "sleep"


def test_unreadable_counts_fall_back_to_the_load_average(two_cores, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(Path, "read_text", lambda self: "cpu  1 2 3 4\n")  # no procs_running line
    assert openmp_wait.runnable_others() is None
    two_cores(0.2)
    assert openmp_wait.set_openmp_wait_policy() == "spin"


def test_this_process_s_own_running_threads_are_not_others(two_cores, monkeypatch: pytest.MonkeyPatch,
                                                          tmp_path: Path) -> None:
    tasks = tmp_path / "task"
    for tid, state in ((10, "R"), (11, "R"), (12, "S")):  # the main thread and a spinning BLAS thread run
        (tasks / str(tid)).mkdir(parents=True)
        (tasks / str(tid) / "stat").write_text(f"{tid} (python (x)) {state} 1 2 3\n")
    monkeypatch.setattr(openmp_wait, "PROC_SELF_TASKS", tasks)
    assert openmp_wait.own_running_threads() == 2
    openmp_wait.PROC_STAT.write_text("cpu  1 2 3 4\nprocs_running 2\n")  # both of them: no other task
    two_cores(1.5)
    assert openmp_wait.runnable_others() == 0.0
    assert openmp_wait.set_openmp_wait_policy() == "spin"
    openmp_wait.PROC_STAT.write_text("cpu  1 2 3 4\nprocs_running 3\n")  # one task of another process
    assert openmp_wait.runnable_others() == 1.0
