"""Options shared by several subcommands: task lists, catalogue file, output folder."""

from __future__ import annotations

import click

from cocotasks.io.errors import CocoTasksError


def parse_task_numbers(text: str | None, option: str = "--tasks") -> list[int] | None:
    """Parse ``"1,5,7"`` (or ``"1-3,9"``) into task numbers; None or empty means all tasks."""
    if not text:
        return None
    numbers: list[int] = []
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        try:
            if "-" in part:
                first, last = (int(p) for p in part.split("-", 1))
                numbers.extend(range(first, last + 1))
            else:
                numbers.append(int(part))
        except ValueError:
            numbers = []
            break
    if not numbers:
        raise CocoTasksError(f"{option}: expected comma-separated task numbers (or ranges like 1-14), got {text!r}")
    return list(dict.fromkeys(numbers))


def task_numbers_callback(ctx: click.Context, param: click.Parameter, value: str | None) -> list[int] | None:
    """click callback form of :func:`parse_task_numbers`, naming the option in its error."""
    return parse_task_numbers(value, f"--{param.name.replace('_', '-')}")


tasks_option = click.option(
    "--tasks", "tasks", default=None, metavar="LIST", help="Task numbers, e.g. 1,5,7 or 1-14 (default: all)."
)
catalogue_option = click.option(
    "--catalogue", "catalogue_path", type=click.Path(dir_okay=False), default=None,
    help="Task catalogue JSON (default: the built-in 14 tasks).",
)
