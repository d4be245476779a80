"""Options shared by several subcommands: task lists, catalogue file, output folder."""

from __future__ import annotations

import click

from cocotasks.errors import CocoTasksError


def parse_task_numbers(text: str | None) -> list[int] | None:
    """Parse ``"1,5,7"`` (or ``"1-3,9"``) into task numbers; None or empty means all tasks."""
    if not text:
        return None
    numbers: list[int] = []
    for part in text.split(","):
        part = part.strip()
        try:
            if "-" in part:
                first, last = (int(p) for p in part.split("-", 1))
                numbers.extend(range(first, last + 1))
            else:
                numbers.append(int(part))
        except ValueError:
            raise CocoTasksError(f"--tasks: not a task number or range: {part!r}") from None
    return list(dict.fromkeys(numbers))


tasks_option = click.option(
    "--tasks", "tasks", default=None, metavar="LIST", help="Task numbers, e.g. 1,5,7 or 1-14 (default: all)."
)
catalogue_option = click.option(
    "--catalogue", "catalogue_path", type=click.Path(dir_okay=False), default=None,
    help="Task catalogue JSON (default: the built-in 14 tasks).",
)
