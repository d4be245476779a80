"""The gunicorn shape ``cocotasks annotate serve`` picks: the measured defaults, or what was asked for."""

from __future__ import annotations

from cocotasks.annotate import serve


def test_sqlite_gets_one_worker_whatever_the_cores(monkeypatch):
    monkeypatch.setattr(serve.os, "cpu_count", lambda: 16)
    assert serve.serve_shape("campaign.db") == (1, 8)
    assert serve.serve_shape("sqlite:////tmp/c.db", threads=4) == (1, 4)


def test_postgres_gets_one_worker_per_two_cores(monkeypatch):
    monkeypatch.setattr(serve.os, "cpu_count", lambda: 16)
    assert serve.serve_shape("postgresql://u@h/db") == (8, 8)
    monkeypatch.setattr(serve.os, "cpu_count", lambda: 2)
    assert serve.serve_shape("postgresql://u@h/db") == (1, 8)
    monkeypatch.setattr(serve.os, "cpu_count", lambda: None)
    assert serve.serve_shape("postgresql://u@h/db", workers=3, threads=2) == (3, 2)
    assert serve.serve_shape("postgresql://u@h/db") == (1, 8)
