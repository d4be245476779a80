"""``cocotasks sample``: draw per-task image lists; ``cocotasks sample check``: their strata composition."""

from __future__ import annotations

from pathlib import Path

import click

from cocotasks.cli_options import parse_task_numbers
from cocotasks.io.atomic import write_json_atomic
from cocotasks.io.image_lists import SPLITS
from cocotasks.sampling.draw import SHORTFALL_RULE
from cocotasks.sampling.lists import check_image_lists, sample_image_lists, union_of_lists
from cocotasks.sampling.strata import IMAGE_CLASSES, parse_mix


@click.group(invoke_without_command=True, no_args_is_help=True, epilog=f"Shortfall rule: {SHORTFALL_RULE}")
@click.option("--instances", type=click.Path(path_type=Path), help="COCO instances JSON the split is drawn from.")
@click.option("--split", type=click.Choice(SPLITS), help="Which lists to write.")
@click.option("--per-task", type=click.IntRange(min=1), help="Images per task [default: 3600 train, 900 test].")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Random seed.")
@click.option("--tasks", metavar="LIST", help="Comma-separated task numbers [default: all of the catalogue].")
@click.option("--catalogue", type=click.Path(path_type=Path), help="Task catalogue file [default: built-in].")
@click.option("--mix", default="0.4,0.4,0.1,0.1", show_default=True,
              help="Shares of the strata: several useful categories, one category with several "
              "instances, a single useful instance, random.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path),
              help="Directory for imgIds_task_{t}_{split}.txt and sampling_manifest.json.")
@click.option("--strict", is_flag=True, help="Fail instead of redistributing when a stratum is short.")
@click.option("--other-split-lists", type=click.Path(file_okay=False, path_type=Path),
              help="Where the other split's lists are [default: --out].")
@click.option("--exclude-other-split", is_flag=True, help="Leave images of the other split's lists out of the pool.")
@click.option("--allow-overlap", is_flag=True, help="Keep pool images that the other split's lists hold.")
@click.pass_context
def sample(
    ctx: click.Context,
    instances: Path | None,
    split: str | None,
    per_task: int | None,
    seed: int,
    tasks: str | None,
    catalogue: Path | None,
    mix: str,
    out: Path | None,
    strict: bool,
    other_split_lists: Path | None,
    exclude_other_split: bool,
    allow_overlap: bool,
) -> None:
    """Draw biased per-task image samples (imgIds lists) from a COCO instances file.

    Per task, relative to its useful categories (COCO classes of the task's supercategories; crowd
    objects are ignored), images with several useful categories, with one useful category and
    several instances, with exactly one useful instance, and uniformly random ones are drawn without
    replacement. The same inputs and seed give byte-identical lists.

    Splits must not overlap: the other split's lists (in --out, or --other-split-lists) are read,
    and a pool holding any of their images is refused unless --exclude-other-split or
    --allow-overlap is given (COCO 2017 files mix the 2014 train and val images).
    """
    if ctx.invoked_subcommand is not None:
        if instances or split or out:
            raise click.UsageError("sampling options go without a subcommand")
        return
    for name, value in (("--instances", instances), ("--split", split), ("--out", out)):
        if value is None:
            raise click.UsageError(f"Missing option '{name}'.")
    if exclude_other_split and allow_overlap:
        raise click.UsageError("--exclude-other-split and --allow-overlap exclude each other")
    result = sample_image_lists(
        instances,
        split,
        per_task=per_task,
        seed=seed,
        tasks=parse_task_numbers(tasks),
        catalogue=catalogue,
        mix=parse_mix(mix),
        out=out,
        strict=strict,
        other_split_lists=other_split_lists,
        overlap="exclude" if exclude_other_split else "allow" if allow_overlap else "refuse",
        progress=True,
    )
    for line in result.warnings:
        click.echo(f"warning: {line}", err=True)
    entry = result.manifest
    click.echo(
        f"wrote {len(result.samples)} {split} lists of {entry['per_task']} images "
        f"(pool {entry['pool_images']} images, seed {seed}) and the manifest to {out}"
    )


@sample.command("check")
@click.option("--lists", required=True, type=click.Path(path_type=Path), help="Directory of imgIds lists.")
@click.option("--instances", required=True, multiple=True, type=click.Path(path_type=Path),
              help="COCO instances JSON to classify the images with (repeat for train and val files).")
@click.option("--split", type=click.Choice([*SPLITS, "both"]), default="both", show_default=True)
@click.option("--tasks", metavar="LIST", help="Comma-separated task numbers [default: every list found].")
@click.option("--catalogue", type=click.Path(path_type=Path), help="Task catalogue file [default: built-in].")
@click.option("--reference", type=click.Path(file_okay=False, path_type=Path),
              help="Another list directory (e.g. the released lists): count the images each list shares with it.")
@click.option("--json", "json_out", type=click.Path(dir_okay=False, path_type=Path),
              help="Also write the table as JSON records.")
def check(
    lists: Path,
    instances: tuple[Path, ...],
    split: str,
    tasks: str | None,
    catalogue: Path | None,
    reference: Path | None,
    json_out: Path | None,
) -> None:
    """Report the strata composition of existing image lists.

    Each listed image the instances file(s) hold is classed by the task's useful categories;
    images the files do not hold are counted as unknown. Percentages are of the known images.
    Random draws can fall in any class, so a list drawn with the default mix shows at least
    40/40/10 % in the first three classes only in expectation.
    """
    table = check_image_lists(
        lists,
        list(instances),
        splits=SPLITS if split == "both" else (split,),
        tasks=parse_task_numbers(tasks),
        catalogue=catalogue,
        reference=reference,
    )
    shown = table.copy()
    known = (table["listed"] - table["unknown"]).clip(lower=1)
    for name in IMAGE_CLASSES:
        shown[name] = [f"{c} ({100 * c / k:.0f}%)" for c, k in zip(table[name], known, strict=True)]
    shown = shown.rename(columns={"one_category_several_instances": "one_category_several", "no_useful_object": "none"})
    click.echo(shown.to_string(index=False))
    unknown, listed = int(table["unknown"].sum()), int(table["listed"].sum())
    click.echo(f"{unknown} of {listed} listed images are not in the instances file(s)")
    for name in dict.fromkeys(table["split"]):
        union = union_of_lists(lists, name, table.loc[table["split"] == name, "task"].tolist())
        click.echo(f"{name}: {union['images']} distinct images over {union['lists']} lists, "
                   f"each in at most {union['max_lists_per_image']}")
    if json_out is not None:
        write_json_atomic(json_out, table.to_dict(orient="records"), indent=True)
