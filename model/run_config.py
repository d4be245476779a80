"""The TOML file of a training run: data paths, model switches, training settings, optional fine-tuning.

::

    seed = 0
    device = "cpu"
    preset = "proposed"          # a row of Tables 2/3 (see presets); [model]/[training] override it
    [data]
    annotations = "annotations"  # paths relative to this file
    features = "features.h5"
    # images = "images"          # needed with [finetune]
    # tasks = [1, 2, 3]          # default: every task file of the train split
    [model]                      # GGNNConfig fields
    [training]                   # TrainConfig fields
    # [finetune]                 # FinetuneConfig fields: train the backbone end to end
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import tomli_w

from cocotasks.io.errors import CocoTasksError, input_error
from cocotasks.model.finetune import FinetuneConfig
from cocotasks.model.ggnn import GGNNConfig
from cocotasks.model.presets import preset
from cocotasks.model.train import TrainConfig

TOP_LEVEL = {"seed", "device", "preset", "data", "model", "training", "finetune"}
DATA_KEYS = {"annotations", "features", "images", "tasks"}


@dataclass(frozen=True)
class RunConfig:
    """A parsed run file; ``document`` is the parsed TOML (stored in checkpoints)."""

    annotations: Path
    features: Path | None
    images: Path | None
    tasks: list[int] | None
    model: GGNNConfig
    training: TrainConfig
    finetune: FinetuneConfig | None
    seed: int
    device: str
    document: dict


def parse_run_config(document: dict, base: Path, source: str | Path) -> RunConfig:
    """Check a run document and resolve its paths against ``base``."""
    unknown = sorted(set(document) - TOP_LEVEL)
    if unknown:
        raise input_error(source, None, f"unknown key(s) {unknown}; known: {sorted(TOP_LEVEL)}")
    data = document.get("data", {})
    if not isinstance(data, dict) or "annotations" not in data:
        raise input_error(source, "data.annotations", "missing field")
    if set(data) - DATA_KEYS:
        raise input_error(source, "data", f"unknown key(s) {sorted(set(data) - DATA_KEYS)}")

    def path(key: str) -> Path | None:
        return None if key not in data else (base / data[key]).resolve()

    try:
        model, training = preset(document.get("preset", "proposed"))
        model = GGNNConfig.from_dict({**model.to_dict(), **document.get("model", {})})
        training = TrainConfig.from_dict({**training.to_dict(), **document.get("training", {})})
        finetune = FinetuneConfig.from_dict(document["finetune"]) if "finetune" in document else None
    except (CocoTasksError, TypeError) as exc:
        raise input_error(source, None, str(exc)) from None
    if model.visual_input == "phi" and finetune is None and "features" not in data:
        raise input_error(source, "data.features", "needed for visual_input = 'phi' (or use [finetune])")
    if finetune is not None and "images" not in data:
        raise input_error(source, "data.images", "needed for fine-tuning")
    tasks = data.get("tasks")
    if tasks is not None and (not isinstance(tasks, list) or not all(isinstance(t, int) for t in tasks)):
        raise input_error(source, "data.tasks", "expected a list of task numbers")
    return RunConfig(path("annotations"), path("features"), path("images"), tasks, model, training, finetune,
                     int(document.get("seed", 0)), str(document.get("device", "cpu")), document)


def load_run_config(path: str | Path) -> RunConfig:
    """Read and check a run file."""
    path = Path(path)
    try:
        document = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise input_error(path, None, "file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise input_error(path, None, f"not valid TOML ({exc})") from None
    return parse_run_config(document, path.parent, path)


def default_run_document(preset_name: str = "proposed", annotations: str = "annotations",
                         features: str = "features.h5") -> str:
    """A complete run file with every setting of ``preset_name`` written out (the paper's defaults)."""
    model, training = preset(preset_name)
    document = {"seed": 0, "device": "cpu", "preset": preset_name,
                "data": {"annotations": annotations, "features": features},
                "model": model.to_dict(), "training": training.to_dict()}
    return tomli_w.dumps(document)
