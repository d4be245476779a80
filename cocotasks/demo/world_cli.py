"""The ``cocotasks demo-world`` command."""

from __future__ import annotations

import time

import click

from cocotasks.demo.world import DEFAULT_IMAGES, SMALL_IMAGES, generate_world
from cocotasks.io.jsonio import load_json


@click.command("demo-world")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Folder to write the world to (empty, or holding an earlier demo world, which is replaced).")
@click.option("--images", type=int, default=None,
              help=f"Number of images over both splits (default {DEFAULT_IMAGES}; {SMALL_IMAGES} with --small).")
@click.option("--seed", type=int, default=0, show_default=True, help="Random seed; the same seed gives the same files.")
@click.option("--small", is_flag=True, help=f"A small world of {SMALL_IMAGES} images for tests (seconds).")
@click.option("--annotators", type=int, default=5, show_default=True, help="Careful annotators voting per image.")
@click.option("--unreliable", type=int, default=0, show_default=True,
              help="Unreliable annotators added to the panel, in turns a random clicker and a contrarian.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def demo_world(out_dir: str, images: int | None, seed: int, small: bool, annotators: int, unreliable: int,
               quiet: bool) -> None:
    """Generate the synthetic demo world (COCO-format images, tasks, votes, detections).

    Writes instances_train.json, instances_val.json, images/, annotations/task_{t}_{split}.json,
    image_lists/, votes_{train,test}.json, detections_test.json and world.json (hidden attributes
    and per-task agreement) under OUT.
    """
    start = time.perf_counter()
    path = generate_world(out_dir, images=images, seed=seed, small=small, annotators=annotators,
                          progress=not quiet, unreliable=unreliable)
    seconds = time.perf_counter() - start
    summary = load_json(path / "world.json")
    rows = summary["tasks"]
    agreement = [r["agreement"] for r in rows if r["agreement"] is not None]
    spread = f"{min(agreement):.3f}-{max(agreement):.3f}" if agreement else "n/a (one annotator)"
    splits = summary["splits"]
    click.echo(f"demo world written to {path} in {seconds:.1f} s: {summary['images']} images "
               f"({splits['train']} train, {splits['test']} test), {len({r['task'] for r in rows})} tasks, "
               f"{len(summary['annotators'])} annotators ({len(summary['unreliable'])} unreliable), agreement {spread}")
