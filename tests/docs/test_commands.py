"""Every ``cocotasks`` command shown in README.md and docs/ parses against the real CLI; the cheap ones run."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from cocotasks.cli import cli
from cocotasks.pipeline.demo import DemoRun, DemoSettings, stage_annotation, stage_sampling, stage_world
from tests.docs.commands import DocCommand, command_path, doc_pages, page_commands

COMMANDS = [command for page in doc_pages() for command in page_commands(page)]

# run end to end on a campaign of the demo world; every other command needs COCO-sized input, a GPU, a server
# or training (the demo runs sampling, features, training, prediction, figures and context)
RUN = {("sample", "check"), ("annotate", "init"), ("annotate", "import"), ("annotate", "add-user"),
       ("annotate", "status"), ("annotate", "quality"), ("annotate", "export"), ("validate",), ("convert",),
       ("catalogue", "show"), ("catalogue", "derive"), ("stats",)}
NEW_CAMPAIGN = {("annotate", "init"), ("annotate", "import")}  # these start without the voted campaign.db
# what the page runs before a command, where the voted campaign is not that: a new campaign, converted task files
BEFORE = {("annotate", "import"): [("annotate", "init", "--db", "campaign.db")],
          ("catalogue", "derive"): [("convert", "--positives", "test_preferred/",
                                     "--instances", "instances_val2014.json", "--out", "dataset/")]}
PASSWORD = "a long enough password\n"


def _reaches(command: DocCommand) -> tuple[str, ...] | None:
    """The (sub)command path of a doc command, or None when it does not parse (which its own test reports)."""
    try:
        return command_path(command.args)
    except click.UsageError:
        return None


def test_the_docs_show_commands_of_every_kind() -> None:
    paths = {_reaches(command) for command in COMMANDS}
    assert paths >= RUN
    assert {("annotate", "serve"), ("train",), ("benchmark",)} <= paths


@pytest.mark.parametrize("command", COMMANDS, ids=str)
def test_a_doc_command_parses_against_the_cli(command: DocCommand) -> None:
    try:
        command_path(command.args)
    except click.UsageError as exc:
        pytest.fail(f"{command}: {exc.format_message()}")


@pytest.mark.parametrize("args", [("annotate", "serv", "--db", "x"), ("validate", "--no-such-option", "x"),
                                  ("catalogue", "show", "extra")])
def test_a_command_that_stopped_parsing_is_caught(args: tuple[str, ...]) -> None:
    with pytest.raises(click.UsageError):
        command_path(args)


def test_continued_lines_and_elisions_are_read_as_one_command(tmp_path: Path) -> None:
    page = tmp_path / "page.md"
    page.write_text("text\n```bash\nKEY=1 cocotasks stats ... \\\n    --out s/   # a comment\n```\n"
                    "```nginx\ncocotasks stats\n```\n", encoding="utf-8")
    [command] = page_commands(page)
    assert (command.line, command.args) == (3, ("stats", "--out", "s/"))


@pytest.fixture(scope="module")
def campaign(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A demo world's campaign, voted and exported as the demo does, under the names the docs use."""
    run = DemoRun(tmp_path_factory.mktemp("campaign"), DemoSettings(60, 40, 20, 64, (), ()), 0, progress=False)
    for stage in (stage_world, stage_sampling, stage_annotation):
        stage(run)
    links = {"instances_train2014.json": "world/instances_train.json",
             "instances_val2014.json": "world/instances_val.json",
             "images": "world/images", "train2014": "world/images", "lists": "image_lists",
             "detections_test.json": "world/detections_test.json"}
    for name, target in links.items():
        (run.out / name).symlink_to(run.out / target)
    invoke(run.out, ("convert", "--to", "positives-only", "--annotations", "dataset/annotations",
                     "--out", "test_preferred", "--split", "test"))
    return run.out


def invoke(cwd: Path, args: tuple[str, ...], stdin: str | None = None) -> str:
    """Run ``cocotasks ARGS`` in process in ``cwd``; its output, or the test fails with it."""
    before = Path.cwd()
    os.chdir(cwd)
    try:
        result = CliRunner().invoke(cli, list(args), input=stdin)
    finally:
        os.chdir(before)
    assert result.exit_code == 0, f"cocotasks {' '.join(args)}: {result.output}{result.exception!r}"
    return result.output


@pytest.mark.slow
@pytest.mark.parametrize("command", [c for c in COMMANDS if _reaches(c) in RUN], ids=str)
def test_a_cheap_doc_command_runs_on_the_demo_campaign(command: DocCommand, campaign: Path, tmp_path: Path) -> None:
    for entry in campaign.iterdir():
        if entry.name in ("campaign.db", "dataset"):
            (shutil.copytree if entry.is_dir() else shutil.copy)(entry, tmp_path / entry.name)
        else:
            (tmp_path / entry.name).symlink_to(entry.resolve())
    path = command_path(command.args)
    if path in NEW_CAMPAIGN:
        (tmp_path / "campaign.db").unlink()
    for args in BEFORE.get(path, []):
        invoke(tmp_path, args)
    invoke(tmp_path, command.args, stdin=PASSWORD * 2)
