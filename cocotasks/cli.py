"""The ``cocotasks`` command: one click group whose subcommands load lazily from their modules."""

from __future__ import annotations

import importlib
import sys

import click

from cocotasks import __version__
from cocotasks.io.errors import CocoTasksError
from cocotasks.openmp_wait import set_openmp_wait_policy

# name -> ("module:attribute" of a click command, one-line help); modules import only when used.
COMMANDS: dict[str, tuple[str, str]] = {
    "benchmark": ("cocotasks.baselines.benchmark_cli:benchmark", "Train and evaluate baselines and ablations; print the paper's Tables 2 and 3."),
    "sample": ("cocotasks.sampling.sample_cli:sample", "Draw biased per-task image samples (imgIds lists) from COCO instances."),
    "catalogue": ("cocotasks.catalogue_cli:catalogue", "Show the task catalogue or derive supercategories."),
    "convert": ("cocotasks.convert_cli:convert", "Convert positives-only task files to the released format."),
    "validate": ("cocotasks.convert_cli:validate", "Check dataset files (task files, lists, instances, votes, detections, positives-only, features)."),
    "check-release": ("cocotasks.release_check_cli:check_release_command",
                      "Check a downloaded coco-tasks/dataset release: sizes, sha256, and that each file reads."),
    "evaluate": ("cocotasks.evaluate_cli:evaluate", "AP@0.5 per task and mAP of task predictions."),
    "demo": ("cocotasks.pipeline.demo:demo", "Run the whole pipeline on the generated demo world and write a report."),
    "demo-world": ("cocotasks.demo.world_cli:demo_world", "Generate the synthetic demo world (COCO-format images, tasks, votes, detections)."),
    "features": ("cocotasks.model.features_cli:features", "Cache backbone crop features for objects (and detections)."),
    "train": ("cocotasks.model.train_cli:train", "Train the GGNN (or an ablation) from a TOML config."),
    "predict": ("cocotasks.model.predict_cli:predict", "Write per-task COCO results for ground-truth boxes or detections."),
    "context": ("cocotasks.model.context_cli:context", "Scene-context analysis of a checkpoint: neighbours by h0 against hT (paper §5)."),
    "annotate": ("cocotasks.annotate.annotate_cli:annotate", "Run an annotation campaign: init, import, users, serve, status, export."),
    "view": ("cocotasks.viewer.view_cli:view", "Browse a dataset split, votes and predictions read-only in the browser."),
    "setup-weights": ("cocotasks.weights_cli:setup_weights", "Place offline ImageNet weights in torch's cache."),
    "stats": ("cocotasks.analysis.stats_cli:stats", "Dataset statistics (Table 1), annotator agreement and figures."),
    "show": ("cocotasks.analysis.show_cli:show", "PNG figures of images: the chosen objects, votes and scored predictions (paper Fig. 3)."),
}


class LazyGroup(click.Group):
    """A group that imports a subcommand's module only when that subcommand is used."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in COMMANDS:
            return None
        module, attribute = COMMANDS[cmd_name][0].split(":")
        return getattr(importlib.import_module(module), attribute)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        rows = [(name, COMMANDS[name][1]) for name in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(__version__, prog_name="cocotasks")
def cli() -> None:
    """COCO-Tasks toolkit: task-driven object detection, from image sampling to the GGNN model.

    Start with `cocotasks demo` to run the whole pipeline on a generated world.
    """


def main(argv: list[str] | None = None) -> None:
    """Entry point: user errors become one line on stderr and exit status 2."""
    set_openmp_wait_policy()  # before any command loads torch (the benchmark command loads it on import)
    try:
        cli.main(args=argv, prog_name="cocotasks", standalone_mode=False)
    except CocoTasksError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)


if __name__ == "__main__":
    main()
