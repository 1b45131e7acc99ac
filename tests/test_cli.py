"""The front door: help, version, and the error path."""

from __future__ import annotations

import subprocess
import sys

import pytest

from inkface import cli


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.startswith("inkface 0.")


def test_help_lists_every_registered_command(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    out = capsys.readouterr().out
    for name in cli.COMMANDS:
        assert name in out
    if cli.BENCHES:
        assert "bench" in out


def test_console_script_runs() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "inkface.cli", "--version"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0
    assert "inkface" in result.stdout
