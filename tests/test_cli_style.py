"""One voice for the command line: every option explained, every error one psoviz line, exit 2."""

from __future__ import annotations

import subprocess
import sys

import click
import pytest
from click.testing import CliRunner

from psoviz.cli import main

from helpers import SCENARIOS


def _commands() -> list[tuple[str, click.Command]]:
    return [(name, command) for name, command in main.commands.items()]


@pytest.mark.parametrize("name,command", _commands(), ids=[name for name, _ in _commands()])
def test_every_option_has_help_text(name, command) -> None:
    missing = [p.opts[0] for p in command.params if isinstance(p, click.Option) and not (p.help or "").strip()]
    assert not missing, f"psoviz {name}: options without help: {missing}"
    assert (command.help or "").strip(), f"psoviz {name} has no description"


@pytest.mark.parametrize("args,says", [
    (["run", str(SCENARIOS / "no_obstacle.yaml"), "--seed", "x"], "Invalid value for '--seed'"),
    (["run", "--bogus"], "No such option '--bogus'"),
    (["run"], "Missing argument 'SCENARIO'"),
    (["nope"], "No such command 'nope'"),
    (["render", "x.rrd", "--view", "4d"], "Invalid value for '--view'"),
], ids=["bad value", "unknown option", "missing argument", "unknown command", "bad choice"])
def test_click_usage_errors_are_one_psoviz_line_exit_2(args, says) -> None:
    out = CliRunner().invoke(main, args, prog_name="psoviz")
    assert out.exit_code == 2, out.output
    assert out.stderr.startswith(f"psoviz: error: {says}") and out.stderr.count("\n") == 1, out.stderr
    assert "--help)" in out.stderr and "Usage:" not in out.stderr


def test_help_and_version_still_exit_0() -> None:
    for args in (["--help"], ["--version"], ["run", "--help"]):
        out = CliRunner().invoke(main, args, prog_name="psoviz")
        assert out.exit_code == 0 and out.stdout, args


def test_the_installed_command_says_it_the_same_way() -> None:
    done = subprocess.run([sys.executable, "-m", "psoviz", "run", "--particles", "0", "x.yaml"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.startswith("psoviz: error: Invalid value for '--particles'") and done.stderr.count("\n") == 1


def test_shell_completion_is_offered_by_click() -> None:
    done = subprocess.run([sys.executable, "-m", "psoviz"], env={**__import__("os").environ,
                          "_PSOVIZ_COMPLETE": "bash_source"}, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and "_psoviz_completion" in done.stdout
