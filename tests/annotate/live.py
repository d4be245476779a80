"""A real gunicorn serving the app on a loopback port, and a keep-alive HTTP client, for tests and benchmarks."""

from __future__ import annotations

import contextlib
import http.client
import json
import os
import re
import socket
import subprocess
import sys
import time
import urllib.parse
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

from cocotasks.annotate.serve import worker_class

CSRF_RE = re.compile(r'name="csrf-token" content="([^"]+)"')


def free_port() -> int:
    """A loopback TCP port nobody listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


APP = "cocotasks.annotate.app:create_app()"


class Server(NamedTuple):
    """A running gunicorn: its loopback port and its master process."""

    port: int
    process: subprocess.Popen


@contextlib.contextmanager
def gunicorn(
    db_url: str,
    workdir: Path,
    workers: int,
    threads: int,
    access_format: str = "%(m)s %(U)s %(s)s %(D)s",
    app: str = APP,
    pythonpath: Path | None = None,
    ready_path: str = "/login",
    port: int | None = None,
    secret: str | None = None,
) -> Iterator[Server]:
    """gunicorn serving the WSGI ``app`` (``module:callable``, also looked up on ``pythonpath``) on ``port``
    (default: a free loopback port), stopped afterwards; yields the server (port and master process) once
    ``GET ready_path`` answers. ``secret``: the app's secret key (default: a random one), so that a server started
    again keeps its sessions' cookies valid.

    The access log (``access_format``) goes to ``workdir/access.log``, errors to ``workdir/gunicorn.log``.
    """
    port = port or free_port()
    env = {
        **os.environ,
        "COCOTASKS_DB": db_url,
        "COCOTASKS_SECRET_KEY": secret or os.urandom(16).hex(),
        "COCOTASKS_INSTANCE": str(workdir / "instance"),
    }
    command = [
        sys.executable, "-m", "gunicorn",
        "--workers", str(workers),
        "--threads", str(threads),
        "--worker-class", worker_class(threads),  # as `cocotasks annotate serve` runs them
        "--keep-alive", "30",
        "--bind", f"127.0.0.1:{port}",
        "--no-control-socket",
        "--log-level", "warning",
        "--access-logfile", str(workdir / "access.log"),
        "--access-logformat", access_format,
        *(["--pythonpath", str(pythonpath)] if pythonpath else []),
        app,
    ]  # fmt: skip
    with open(workdir / "gunicorn.log", "w") as log:  # the child keeps its own copy of the descriptor
        server = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=log)
    try:
        _wait_until_up(server, port, workdir, ready_path)
        yield Server(port, server)
    finally:
        server.terminate()
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()


def _wait_until_up(server: subprocess.Popen, port: int, workdir: Path, path: str) -> None:
    for _ in range(300):
        if server.poll() is not None:
            raise RuntimeError(f"gunicorn exited: {(workdir / 'gunicorn.log').read_text()[-2000:]}")
        try:
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=2)
            conn.request("GET", path)
            if conn.getresponse().status in (200, 405):
                return
        except OSError:
            time.sleep(0.1)
    raise RuntimeError("gunicorn did not answer within 30 s")


class Client:
    """One browser's keep-alive HTTP connection with its session cookie and CSRF token."""

    def __init__(self, port: int) -> None:
        self.conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        self.cookies: dict[str, str] = {}
        self.token = ""

    def request(self, method: str, path: str, body: bytes | None = None, headers: dict | None = None):
        """``(status, body, headers)``; the cookies it sets are kept."""
        headers = dict(headers or {})
        if self.cookies:
            headers["Cookie"] = "; ".join(f"{k}={v}" for k, v in self.cookies.items())
        try:
            self.conn.request(method, path, body=body, headers=headers)
            response = self.conn.getresponse()
        except (ConnectionError, http.client.RemoteDisconnected):
            # the server closed an idle keep-alive connection: reconnect once, as browsers do
            # (every call here is safe to repeat: next job renews the same lease, submit is idempotent)
            self.conn.close()
            self.conn.request(method, path, body=body, headers=headers)
            response = self.conn.getresponse()
        data = response.read()
        for name, value in response.getheaders():
            if name.lower() == "set-cookie":
                key, _, rest = value.partition("=")
                self.cookies[key] = rest.split(";", 1)[0]
        return response.status, data, dict(response.getheaders())

    def try_login(self, name: str, password: str) -> tuple[int, dict]:
        """Post the login form as a browser would; ``(status, headers)`` of the answer."""
        _, page, _ = self.request("GET", "/login")
        token = CSRF_RE.search(page.decode()).group(1)
        form = urllib.parse.urlencode({"name": name, "password": password, "csrf_token": token}).encode()
        status, _, headers = self.request("POST", "/login", form, {"Content-Type": "application/x-www-form-urlencoded"})
        return status, headers

    def login(self, name: str, password: str) -> None:
        """Log in and keep the page's CSRF token for API calls."""
        status, _ = self.try_login(name, password)
        if status != 302:
            raise RuntimeError(f"login of {name} failed: HTTP {status}")
        _, page, _ = self.request("GET", "/")
        self.token = CSRF_RE.search(page.decode()).group(1)

    def post_json(self, path: str, payload: dict) -> tuple[int, dict, float]:
        """``(status, JSON body, seconds)`` of an API call."""
        start = time.perf_counter()
        status, data, _ = self.request(
            "POST", path, json.dumps(payload).encode(), {"Content-Type": "application/json", "X-CSRFToken": self.token}
        )
        return status, json.loads(data), time.perf_counter() - start
