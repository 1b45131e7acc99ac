"""The code style the project holds itself to: ruff (lint + format) and strict mypy on every
package (``tests/typecheck.py``: the packages as the wheel lays them out)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _tool(name: str) -> str:
    path = shutil.which(name, path=str(Path(sys.executable).parent))
    if path is None:
        pytest.skip(f"{name} is not installed (pip install -e '.[dev]')")
    return path


@pytest.mark.parametrize("args", [["check", "."], ["format", "--check", "."]])
def test_ruff(args: list[str]) -> None:
    result = subprocess.run(
        [_tool("ruff"), *args], cwd=REPO, capture_output=True, text=True, check=False
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_mypy_strict_on_every_package() -> None:
    _tool("mypy")
    from typecheck import run_mypy

    result = run_mypy(["inkface"])
    assert result.returncode == 0, result.stdout + result.stderr
