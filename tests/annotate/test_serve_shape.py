"""The gunicorn shape ``cocotasks annotate serve`` picks: the measured defaults, or what was asked for."""

from __future__ import annotations

from cocotasks.annotate import serve


def test_sqlite_gets_one_worker_per_core_up_to_two(monkeypatch):
    monkeypatch.setattr(serve.os, "cpu_count", lambda: 16)
    assert serve.serve_shape("campaign.db") == (2, 4)
    assert serve.serve_shape("sqlite:////tmp/c.db", threads=8) == (2, 8)
    monkeypatch.setattr(serve.os, "cpu_count", lambda: 1)
    assert serve.serve_shape("campaign.db") == (1, 4)


def test_postgres_gets_one_worker_per_core(monkeypatch):
    monkeypatch.setattr(serve.os, "cpu_count", lambda: 16)
    assert serve.serve_shape("postgresql://u@h/db") == (16, 4)
    monkeypatch.setattr(serve.os, "cpu_count", lambda: 2)
    assert serve.serve_shape("postgresql://u@h/db") == (2, 4)
    monkeypatch.setattr(serve.os, "cpu_count", lambda: None)
    assert serve.serve_shape("postgresql://u@h/db", workers=3, threads=2) == (3, 2)
    assert serve.serve_shape("postgresql://u@h/db") == (1, 4)
