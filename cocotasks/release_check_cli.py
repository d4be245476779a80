"""``cocotasks check-release``: is a downloaded COCO-Tasks release complete, as released, and readable?"""

from __future__ import annotations

import click
from tqdm import tqdm

from cocotasks.io.errors import CocoTasksError
from cocotasks.release_check import check_release, read_manifest


@click.command("check-release")
@click.argument("release", type=click.Path(file_okay=False))
@click.option("--manifest", type=click.Path(dir_okay=False), default=None,
              help="Manifest of the released files (default: the one shipped with the toolkit).")
@click.option("--progress/--no-progress", default=True, show_default=True, help="Show a progress bar.")
def check_release_command(release: str, manifest: str | None, progress: bool) -> None:
    """Check the files of the authors' coco-tasks/dataset release in RELEASE (a `git lfs` clone) against the
    manifest's sizes and sha256, and read each one through the toolkit's readers; one line per file: ok,
    missing, truncated (smaller than released, or an LFS pointer), different (another hash) or unreadable."""
    entries = read_manifest(manifest)
    checks = []
    for check in tqdm(check_release(release, entries), total=len(entries), desc="check-release", unit="file",
                      disable=not progress, leave=False):
        checks.append(check)
        tqdm.write(f"{check.status:<10} {check.name}: {check.detail}")
    bad = [c for c in checks if not c.ok]
    if bad:
        raise CocoTasksError(f"{release}: {len(bad)} of {len(checks)} released files are not as released "
                             f"({', '.join(sorted({c.status for c in bad}))})")
    click.echo(f"{release}: all {len(checks)} released files ok")
