"""Serving the app under gunicorn (never Flask's debug server): worker processes and threads."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from gunicorn.app.base import BaseApplication

from cocotasks.annotate.app import create_app
from cocotasks.annotate.context import STORE_KEY


class AnnotationServer(BaseApplication):
    """gunicorn running :func:`create_app` in every worker (each worker opens its own connections)."""

    def __init__(self, app_config: Mapping[str, Any], options: Mapping[str, Any]) -> None:
        self.app_config = dict(app_config)
        self.options = dict(options)
        super().__init__()

    def load_config(self) -> None:
        for key, value in self.options.items():
            self.cfg.set(key, value)

    def load(self):
        return create_app(self.app_config)


def serve(app_config: Mapping[str, Any], host: str, port: int, workers: int, threads: int) -> None:
    """Check the configuration once, then run gunicorn on ``host:port`` until interrupted."""
    create_app(app_config).extensions[STORE_KEY].close()  # fail here, before forking, on bad config
    options = {
        "bind": f"{host}:{port}",
        "workers": workers,
        "threads": threads,
        "worker_class": "gthread" if threads > 1 else "sync",
        "timeout": 60,
        "keepalive": 15,
        "graceful_timeout": 10,
        "accesslog": "-",
        "loglevel": "info",
    }
    AnnotationServer(app_config, options).run()
