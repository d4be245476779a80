"""A throwaway PostgreSQL server (Debian's binaries, initdb + pg_ctl) on a loopback port, for tests and benchmarks.

``COCOTASKS_TEST_PG_URL`` (an empty database the tests may fill) is used instead when it is set.
"""

from __future__ import annotations

import contextlib
import glob
import os
import pwd
import shutil
import socket
import subprocess
import tempfile
import uuid
from collections.abc import Iterator
from pathlib import Path

PG_URL_ENV = "COCOTASKS_TEST_PG_URL"
_CLUSTERS: dict[str, tuple[Path, Path]] = {}  # server URL -> (binaries, data folder) of the clusters started here


def postgres_bin() -> Path | None:
    """The folder of Debian's PostgreSQL server binaries (newest version), or None."""
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/pg_ctl"), key=lambda p: int(Path(p).parts[-3]))
    if found:
        return Path(found[-1]).parent
    on_path = shutil.which("pg_ctl")
    return Path(on_path).parent if on_path else None


def postgres_available() -> bool:
    """Whether a server URL is configured or one can be started here (as root: by the ``postgres`` user)."""
    if os.environ.get(PG_URL_ENV):
        return True
    if postgres_bin() is None:
        return False
    if os.geteuid() == 0:
        try:
            pwd.getpwnam("postgres")
        except KeyError:
            return False
    return True


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _as_postgres(command: list[str]) -> list[str]:
    """PostgreSQL refuses to run as root: run its binaries as the ``postgres`` user then."""
    return ["runuser", "-u", "postgres", "--", *command] if os.geteuid() == 0 else command


@contextlib.contextmanager
def postgres_server() -> Iterator[str]:
    """Yield the URL of a server: the configured one, or a fresh cluster stopped and deleted afterwards."""
    if os.environ.get(PG_URL_ENV):
        yield os.environ[PG_URL_ENV]
        return
    bindir = postgres_bin()
    if bindir is None:
        raise RuntimeError("no PostgreSQL binaries found (apt-get install postgresql)")
    root = Path(tempfile.mkdtemp(prefix="cocotasks-pg-"))
    os.chmod(root, 0o755)
    data = root / "data"
    if os.geteuid() == 0:
        shutil.chown(root, "postgres", "postgres")
    port = _free_port()
    run = dict(check=True, capture_output=True, text=True)
    try:
        subprocess.run(
            _as_postgres(
                [str(bindir / "initdb"), "-D", str(data), "-U", "postgres", "-A", "trust", "--no-sync", "-E", "UTF8"]
            ),
            **run,
        )
        options = (
            f"-c listen_addresses=127.0.0.1 -p {port} -k {root} "
            "-c fsync=off -c synchronous_commit=off -c max_connections=200"
        )
        subprocess.run(
            _as_postgres(
                [
                    str(bindir / "pg_ctl"),
                    "-D",
                    str(data),
                    "-o",
                    options,
                    "-l",
                    str(root / "log"),
                    "-w",
                    "-t",
                    "60",
                    "start",
                ]
            ),
            **run,
        )
        url = f"postgresql+psycopg://postgres@127.0.0.1:{port}/postgres"
        _CLUSTERS[url] = (bindir, data)
        try:
            yield url
        finally:
            _CLUSTERS.pop(url, None)
            subprocess.run(
                _as_postgres([str(bindir / "pg_ctl"), "-D", str(data), "-m", "immediate", "-w", "stop"]),
                capture_output=True,
            )
    except subprocess.CalledProcessError as exc:
        raise RuntimeError(f"could not start PostgreSQL: {exc.stderr or exc.stdout}") from None
    finally:
        shutil.rmtree(root, ignore_errors=True)


def restart_postgres(server_url: str) -> None:
    """Restart a server that :func:`postgres_server` started (a fast shutdown: open connections are cut, what
    was committed is kept), waiting until it accepts connections again."""
    bindir, data = _CLUSTERS[server_url]
    command = [str(bindir / "pg_ctl"), "-D", str(data), "-l", str(data.parent / "log"), "-m", "fast", "-w", "-t", "60"]
    subprocess.run(_as_postgres([*command, "restart"]), check=True, capture_output=True)


def fresh_database(server_url: str) -> str:
    """Create an empty database on the server and return its URL."""
    import psycopg

    name = "cocotasks_" + uuid.uuid4().hex[:12]
    plain = server_url.replace("postgresql+psycopg://", "postgresql://")
    with psycopg.connect(plain, autocommit=True) as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    base, _, _ = server_url.rpartition("/")
    return f"{base}/{name}"
