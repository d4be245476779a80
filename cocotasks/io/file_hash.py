"""SHA-256 of a file, computed once per file version (path, size, modification time)."""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path


@functools.cache
def _digest(path: Path, size: int, mtime_ns: int) -> str:
    with path.open("rb") as handle:
        return hashlib.file_digest(handle, "sha256").hexdigest()


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of the file's bytes (a file that has not changed is not read again)."""
    path = Path(path)
    info = path.stat()
    return _digest(path.resolve(), info.st_size, info.st_mtime_ns)
