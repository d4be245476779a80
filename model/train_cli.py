"""``cocotasks train``: train the GGNN (or an ablation) from a TOML run file, resuming if possible."""

from __future__ import annotations

from dataclasses import asdict, replace
from pathlib import Path

import click

from cocotasks.cli_options import task_numbers_callback


@click.command("train")
@click.option("--config", "config_path", type=click.Path(dir_okay=False), help="Run file (TOML).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), help="Run directory: checkpoints and log.")
@click.option("--seed", type=int, help="Override the run file's seed.")
@click.option("--threads", type=click.IntRange(1), help="Torch CPU threads (default: torch's choice).")
@click.option("--device", help="Override the run file's device (cpu, cuda).")
@click.option("--finetune", is_flag=True, help="Train the backbone end to end (needs data.images).")
@click.option("--init-config", "init_path", type=click.Path(dir_okay=False),
              help="Write a complete run file with the paper's defaults and stop.")
@click.option("--preset", "preset_name", default="proposed", show_default=True,
              help="With --init-config: the row of Tables 2/3 to write (e.g. classifier, proposed-fusion).")
@click.option("--protocol", type=click.Choice(["paper", "authors"]), default="paper", show_default=True,
              help="With --init-config: the preset as the paper's text or as the authors' released code.")
@click.option("--tasks", callback=task_numbers_callback, metavar="LIST",
              help="Override the run file's data.tasks, e.g. 1-7 (default: every task file of the split).")
@click.option("--split", default="train", show_default=True, type=click.Choice(["train", "test"]),
              help="The split to train on.")
def train(config_path: str | None, out_dir: str | None, seed: int | None, threads: int | None, device: str | None,
          finetune: bool, init_path: str | None, preset_name: str, protocol: str, tasks: list[int] | None,
          split: str) -> None:
    """Train for the configured epochs, one checkpoint per epoch; continues from the last checkpoint in --out."""
    from cocotasks.model.threads import configure_threads

    configure_threads(threads)
    from cocotasks.io.atomic import write_text_atomic
    from cocotasks.io.errors import CocoTasksError
    from cocotasks.model.run_config import default_run_document

    if init_path:
        write_text_atomic(init_path, default_run_document(preset_name, protocol=protocol))
        click.echo(f"wrote {init_path}")
        return
    if not config_path or not out_dir:
        raise CocoTasksError("train: --config and --out are required (or --init-config FILE)")
    run_training(Path(config_path), Path(out_dir), seed, device, finetune, tasks, split)


def run_training(config_path: Path, out_dir: Path, seed: int | None, device: str | None, finetune: bool,
                 tasks: list[int] | None = None, split: str = "train") -> None:
    """Load data of ``split`` (``tasks`` overriding the run file's), train (resuming from ``out_dir``), and
    log the loss of every epoch; ``out_dir/provenance.json`` records the run."""
    from cocotasks.io.atomic import write_json_atomic
    from cocotasks.io.errors import input_error
    from cocotasks.io.feature_file import FeatureCache
    from cocotasks.model.checkpoints import latest_checkpoint, load_checkpoint, save_checkpoint
    from cocotasks.model.finetune import FinetuneConfig
    from cocotasks.model.ggnn_estimator import GGNNEstimator
    from cocotasks.model.run_config import load_run_config
    from cocotasks.provenance import describe_difference, differing_settings, provenance, write_provenance
    from cocotasks.split import load_split

    config = load_run_config(config_path)
    if finetune and config.finetune is None:
        config = replace(config, finetune=FinetuneConfig())
    if config.finetune is not None and config.images is None:
        raise input_error(config_path, "data.images", "needed for fine-tuning")
    if tasks is not None:
        config = replace(config, tasks=tasks, document={**config.document,
                                                        "data": {**config.document["data"], "tasks": tasks}})
    run = {**config.document, "seed": seed if seed is not None else config.seed,
           "device": device or config.device, "finetune": config.finetune.to_dict() if config.finetune else None,
           "split": split if split != "train" else None}
    run = {k: v for k, v in run.items() if v is not None}
    use_features = config.model.visual_input == "phi" and config.finetune is None
    cache = FeatureCache(config.features) if use_features else None
    tag = asdict(cache.tag) if cache is not None else None
    data = load_split(config.annotations, split, features=cache,
                      tasks=config.tasks, images_dir=config.images if config.finetune else None)
    estimator = GGNNEstimator(config.model, config.training, seed=run["seed"], device=run["device"],
                              finetune=config.finetune, progress=True, warm_start=True)
    last = latest_checkpoint(out_dir)
    if last is not None:
        saved = load_checkpoint(last)
        differing = differing_settings(_identity(saved["run"]), _identity(run))
        if differing:
            raise input_error(last, "run", "this run directory was trained with other settings ("
                              f"{describe_difference(saved['run'], run, differing)}); use another --out")
        estimator.load_state_dict(saved)
        click.echo(f"resuming from {last} (epoch {saved['epochs_done']})")
    log = out_dir / "training_log.json"

    def after_epoch(est: GGNNEstimator) -> None:
        path = save_checkpoint(out_dir, est, run, tag)
        losses = ", ".join(f"{x:.4f}" for x in est.history_[-1])
        click.echo(f"epoch {est.epochs_done_}/{config.training.epochs}: loss {losses} -> {path.name}")
        write_json_atomic(log, {"epochs": [{"epoch": i + 1, "loss": h} for i, h in enumerate(est.history_)]},
                          indent=True)

    out_dir.mkdir(parents=True, exist_ok=True)
    inputs = {"run_file": config_path, "annotations": config.annotations,
              "features": config.features if use_features else None}
    write_provenance(out_dir, provenance("train", _identity(run), inputs))
    estimator.fit(data, callback=after_epoch)
    click.echo(f"trained {len(data.tasks)} task(s) on {data.n_images} images, {data.n_objects} objects")


def _identity(run: dict) -> dict:
    """The settings that define a run (the device may change between sessions)."""
    return {k: v for k, v in run.items() if k != "device"}
