"""Serving an app under gunicorn (never Flask's debug server): worker processes and threads."""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from flask import Flask
from gunicorn.app.base import BaseApplication

from cocotasks.annotate.db import database_url

# default gunicorn shapes, chosen from benchmarks/bench_annotate.py's sweep (1x4, 1x8, 2x2, 2x4, 2x8; see the README)
THREADS_PER_WORKER = 4  # 2 and 4 led back to back (8 trailed); at a human pace 4 kept PostgreSQL's p95 lower
SQLITE_MAX_WORKERS = 2  # SQLite's writes are serialised: more processes would only queue on its file lock


class AnnotationServer(BaseApplication):
    """gunicorn running ``make_app()`` in every worker (each worker opens its own connections)."""

    def __init__(self, make_app: Callable[[], Flask], options: Mapping[str, Any]) -> None:
        self.make_app = make_app
        self.options = dict(options)
        super().__init__()

    def load_config(self) -> None:
        for key, value in self.options.items():
            self.cfg.set(key, value)

    def load(self):
        return self.make_app()


def serve_shape(db_url: str, workers: int | None = None, threads: int | None = None) -> tuple[int, int]:
    """(workers, threads) to serve ``db_url`` with: those given, else the measured defaults for its database.

    One worker per CPU core, at most :data:`SQLITE_MAX_WORKERS` for SQLite: on two cores two workers served
    1.5-2.0x the API requests of one (1x8) on SQLite and 1.3-1.4x on PostgreSQL.
    """
    cores = os.cpu_count() or 1
    sqlite = database_url(db_url).startswith("sqlite")
    default_workers = min(cores, SQLITE_MAX_WORKERS) if sqlite else cores
    return workers or default_workers, threads or THREADS_PER_WORKER


def worker_class(threads: int) -> str:
    """gunicorn's worker class for ``threads`` threads a worker: gthread, or the plain sync worker for one."""
    return "gthread" if threads > 1 else "sync"


def serve(
    make_app: Callable[[], Flask], host: str, port: int, workers: int, threads: int, control_socket: Path | None = None
) -> None:
    """Run gunicorn on ``host:port``, each worker serving ``make_app()``.

    ``control_socket``: where gunicorn's control socket goes; None: no socket (two servers on one
    machine would otherwise share ``~/.gunicorn/gunicorn.ctl``, and stopping one removes the other's).
    """
    options = {
        "bind": f"{host}:{port}",
        "workers": workers,
        "threads": threads,
        "worker_class": worker_class(threads),
        "timeout": 60,
        "keepalive": 15,
        "graceful_timeout": 10,
        "accesslog": "-",
        "loglevel": "info",
        **({"control_socket": str(control_socket)} if control_socket else {"control_socket_disable": True}),
    }
    AnnotationServer(make_app, options).run()
