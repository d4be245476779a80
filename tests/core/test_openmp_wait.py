"""The OpenMP wait policy: a short spin on an idle machine, sleep on a busy one, the user's own kept."""

from __future__ import annotations

import os

import pytest

from cocotasks import openmp_wait


@pytest.fixture
def two_cores(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.delenv("OMP_WAIT_POLICY", raising=False)
    monkeypatch.delenv("GOMP_SPINCOUNT", raising=False)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})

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
