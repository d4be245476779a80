"""``cocotasks catalogue``: show the task catalogue, or derive its supercategories from annotations."""

from __future__ import annotations

import click

from cocotasks.catalogue import load_catalogue
from cocotasks.cli_options import catalogue_option
from cocotasks.io.atomic import write_json_atomic
from cocotasks.io.positives_only import preferred_objects
from cocotasks.supercategories import DEFAULT_SHARE_THRESHOLD, derive_catalogue, supercategory_shares


@click.group()
def catalogue() -> None:
    """The 14 tasks: names, prompts and the COCO supercategories useful for each."""


@catalogue.command()
@catalogue_option
def show(catalogue_path: str | None) -> None:
    """Print the catalogue (built-in, or the file given)."""
    cat = load_catalogue(catalogue_path)
    for t in cat:
        click.echo(f"{t.number:>2}  {t.name:<26} {', '.join(t.supercategories)}")
        click.echo(f"    {t.prompt}")


@catalogue.command()
@click.option("--annotations", required=True, type=click.Path(exists=True, file_okay=False),
              help="Annotated dataset: released task files or positives-only coco_task_*.json.")
@click.option("--split", default=None, type=click.Choice(["train", "test"]), help="Only this split (default: all).")
@click.option("--threshold", default=DEFAULT_SHARE_THRESHOLD, show_default=True, type=click.FloatRange(0, 1),
              help="Minimum share of a task's chosen objects for a supercategory to count as useful.")
@click.option("--out", required=True, type=click.Path(dir_okay=False), help="Catalogue JSON to write.")
@catalogue_option
def derive(annotations: str, split: str | None, threshold: float, out: str, catalogue_path: str | None) -> None:
    """Derive useful supercategories: those holding >= THRESHOLD of a task's chosen objects."""
    preferred, _ = preferred_objects(annotations, split)
    derived = derive_catalogue(load_catalogue(catalogue_path), preferred, threshold)
    shares = supercategory_shares(preferred)
    for t in derived:
        row = shares[shares["task"] == t.number]
        detail = ", ".join(f"{r.supercategory} {r.share:.1%}" for r in row.itertuples()) or \
            "no chosen object: kept from the base catalogue"
        click.echo(f"{t.number:>2} {t.name:<26} -> {', '.join(t.supercategories)}   ({detail})")
    write_json_atomic(out, derived.to_json(), indent=True)
