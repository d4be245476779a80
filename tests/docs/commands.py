"""The ``cocotasks`` command lines shown in the fenced code blocks of README.md and docs/*.md."""

from __future__ import annotations

import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import click

from cocotasks.cli import cli

ROOT = Path(__file__).resolve().parents[2]
FENCE = re.compile(r"^```(\w*)\s*$")
SHELL_FENCES = {"", "bash", "sh", "console"}
ENV_ASSIGNMENT = re.compile(r"^[A-Z_][A-Z0-9_]*=")


@dataclass(frozen=True)
class DocCommand:
    """One command line of a page: where it is, and its arguments after ``cocotasks``."""

    page: str
    line: int
    args: tuple[str, ...]

    def __str__(self) -> str:
        return f"{self.page}:{self.line}: cocotasks {shlex.join(self.args)}"


def doc_pages() -> list[Path]:
    """README.md and every page under docs/."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _shell_lines(text: str) -> list[tuple[int, str]]:
    """(line number, logical line) of the shell fences of a page, continuation lines joined."""
    lines: list[tuple[int, str]] = []
    fence: str | None = None
    pending: tuple[int, str] | None = None
    for number, raw in enumerate(text.splitlines(), 1):
        match = FENCE.match(raw.strip())
        if match:
            fence = None if fence is not None else match.group(1)
            continue
        if fence not in SHELL_FENCES:
            continue
        start, joined = pending if pending else (number, "")
        joined += raw.rstrip()
        if joined.endswith("\\"):
            pending = (start, joined[:-1] + " ")
            continue
        pending = None
        lines.append((start, joined))
    return lines


def page_commands(page: Path) -> list[DocCommand]:
    """The ``cocotasks`` commands of one page; ``...`` (an elided part of a line) is left out."""
    commands = []
    for number, line in _shell_lines(page.read_text(encoding="utf-8")):
        words = shlex.split(line, comments=True)
        while words and ENV_ASSIGNMENT.match(words[0]):
            words.pop(0)
        if words and words[0] == "cocotasks":
            args = tuple(word for word in words[1:] if word != "...")
            name = page.relative_to(ROOT) if page.is_relative_to(ROOT) else page
            commands.append(DocCommand(str(name), number, args))
    return commands


def command_path(args: tuple[str, ...]) -> tuple[str, ...]:
    """Parse ``args`` against the real CLI without running it; the names of the (sub)commands it reaches.

    Raises click's ``UsageError`` for an unknown subcommand or option, an option without its value, or an
    extra argument. Values are not checked (the files the docs name need not exist here).
    """
    command: click.Command = cli
    ctx: click.Context | None = None
    path: list[str] = []
    rest = list(args)
    while True:
        ctx = command.make_context(command.name or "cocotasks", [], parent=ctx, resilient_parsing=True)
        ctx.resilient_parsing = False  # the parser raises on an unknown option only when not resilient
        _, positional, _ = command.make_parser(ctx).parse_args(rest)
        if not isinstance(command, click.Group):
            arguments = [p.nargs for p in command.params if isinstance(p, click.Argument)]
            if -1 not in arguments and len(positional) > sum(arguments):
                raise click.UsageError(f"unexpected extra arguments {positional[sum(arguments):]}", ctx)
            return tuple(path)
        if not positional:
            return tuple(path)
        sub = command.get_command(ctx, positional[0])
        if sub is None:
            raise click.UsageError(f"no such command {positional[0]!r}", ctx)
        path.append(positional[0])
        command, rest = sub, positional[1:]
