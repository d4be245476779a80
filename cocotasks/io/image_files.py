"""Image files named by COCO ``file_name``s, found in an images folder or one folder below it."""

from __future__ import annotations

from pathlib import Path

from cocotasks.errors import input_error


def resolve_image_paths(images_dir: str | Path, file_names: list[str]) -> tuple[Path, ...]:
    """Find each image in ``images_dir`` or one folder below it (e.g. ``train2014/``)."""
    images_dir = Path(images_dir)
    if not images_dir.is_dir():
        raise input_error(images_dir, None, "images directory not found")
    found: dict[str, Path] = {}
    for folder in [images_dir, *sorted(p for p in images_dir.iterdir() if p.is_dir())]:
        for p in folder.iterdir():
            found.setdefault(p.name, p)
    paths = []
    for name in file_names:
        path = images_dir / name if (images_dir / name).is_file() else found.get(Path(name).name)
        if path is None:
            raise input_error(images_dir, None, f"image {name!r} not found (nor one folder below)")
        paths.append(path)
    return tuple(paths)
