import subprocess
import sys

import pytest
from click.testing import CliRunner

from cocotasks.cli import COMMANDS, cli


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_subcommand_explains_itself(name):
    result = CliRunner().invoke(cli, [name, "--help"])
    assert result.exit_code == 0, result.output
    assert "Usage:" in result.output and len(result.output.splitlines()) > 3


def test_top_level_help_lists_commands():
    result = CliRunner().invoke(cli, ["--help"])
    assert result.exit_code == 0
    for name in COMMANDS:
        assert name in result.output


def test_user_error_is_one_line_without_traceback(tmp_path):
    missing = tmp_path / "nope"
    missing.mkdir()
    proc = subprocess.run([sys.executable, "-m", "cocotasks.cli", "evaluate", "--annotations", str(missing),
                           "--predictions", str(missing), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0
    assert proc.stderr.startswith("error: ") and "no task_*_test.json annotation files" in proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "o").exists()


def test_task_numbers_parse_lists_and_ranges_and_name_the_option():
    from cocotasks.cli_options import parse_task_numbers
    from cocotasks.io.errors import CocoTasksError

    assert parse_task_numbers("1-3,9, 2") == [1, 2, 3, 9]
    assert parse_task_numbers(None) is None and parse_task_numbers("") is None
    for bad in ("1,x", ",", "3-"):
        with pytest.raises(CocoTasksError, match="^--class-tasks: expected comma-separated task numbers"):
            parse_task_numbers(bad, "--class-tasks")
