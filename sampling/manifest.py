"""``sampling_manifest.json``: what produced the image lists of a directory, one entry per split."""

from __future__ import annotations

import hashlib
from importlib import resources
from pathlib import Path

import numpy as np
import orjson

import cocotasks
from cocotasks.catalogue import Catalogue
from cocotasks.io.atomic import write_json_atomic
from cocotasks.io.errors import input_error
from cocotasks.io.file_hash import file_sha256
from cocotasks.io.jsonio import load_json

MANIFEST_NAME = "sampling_manifest.json"
MANIFEST_FORMAT = "cocotasks-sampling-manifest/1"


def describe_catalogue(catalogue: Catalogue, path: str | Path | None) -> dict:
    """Where the catalogue came from and the SHA-256 of its file (the packaged one when built in)."""
    if path is not None:
        return {"source": str(path), "sha256": file_sha256(path)}
    if catalogue.source == "built-in catalogue":
        data = resources.files("cocotasks").joinpath("data/tasks.json").read_bytes()
        return {"source": catalogue.source, "sha256": hashlib.sha256(data).hexdigest()}
    content = orjson.dumps(catalogue.to_json(), option=orjson.OPT_SORT_KEYS)
    return {"source": catalogue.source, "sha256_of_content": hashlib.sha256(content).hexdigest()}


def tool_versions() -> dict:
    """The versions that decide the sample: this toolkit and numpy (its random streams)."""
    return {"name": "cocotasks", "version": cocotasks.__version__, "numpy": np.__version__}


def merged_manifest(directory: str | Path, split: str, entry: dict) -> dict:
    """The directory's manifest with ``split`` replaced by ``entry`` (other splits are kept)."""
    path = Path(directory) / MANIFEST_NAME
    splits: dict = {}
    if path.exists():
        old = load_json(path)
        if not isinstance(old, dict) or old.get("format") != MANIFEST_FORMAT or not isinstance(old.get("splits"), dict):
            raise input_error(path, "format", f"not a {MANIFEST_FORMAT} file; move it away to write lists here")
        splits = {name: value for name, value in old["splits"].items() if name != split}
    splits[split] = entry
    return {"format": MANIFEST_FORMAT, "splits": dict(sorted(splits.items()))}


def write_manifest(directory: str | Path, manifest: dict) -> Path:
    """Write the manifest atomically and return its path."""
    path = Path(directory) / MANIFEST_NAME
    write_json_atomic(path, manifest, indent=True)
    return path
