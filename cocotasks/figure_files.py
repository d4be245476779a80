"""Matplotlib figures as file bytes, written atomically."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

from matplotlib.figure import Figure

from cocotasks.io.atomic import write_bytes_atomic


def figure_bytes(fig: Figure, fmt: str = "png", dpi: int = 150) -> bytes:
    """The figure encoded as ``fmt`` (png, pdf, svg)."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format=fmt, dpi=dpi)
    return buffer.getvalue()


def write_figure(fig: Figure, stem: str | Path, formats: Sequence[str] = ("png",), dpi: int = 150) -> list[Path]:
    """Write ``stem.{fmt}`` for each format atomically; the paths written."""
    paths = [Path(f"{stem}.{fmt}") for fmt in formats]
    for path, fmt in zip(paths, formats, strict=True):
        write_bytes_atomic(path, figure_bytes(fig, fmt, dpi))
    return paths
