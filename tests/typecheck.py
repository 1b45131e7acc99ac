"""Strict mypy on the ``inkface`` packages, laid out as the wheel installs them.

pyproject.toml maps the source folders (``protocol/``, ``sender/``...) to
``inkface.protocol``... through setuptools' package-dir; the editable install resolves
that with an import hook, which mypy does not run. So this builds a tree of symbolic
links, ``inkface/`` with the folders as its subpackages, and checks ``-p inkface`` (or
the packages named) there. ``python tests/typecheck.py [inkface.receiver ...]``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SUBPACKAGES = ("protocol", "sender", "receiver", "artsets")


def link_tree(into: Path) -> Path:
    """``into/inkface``: links to inkface/'s entries and to the four source folders."""
    package = into / "inkface"
    package.mkdir()
    for entry in sorted((ROOT / "inkface").iterdir()):
        if entry.name != "__pycache__":
            (package / entry.name).symlink_to(entry)
    for name in SUBPACKAGES:
        (package / name).symlink_to(ROOT / name)
    return package


def run_mypy(packages: list[str]) -> subprocess.CompletedProcess[str]:
    with tempfile.TemporaryDirectory(prefix="inkface-mypy-") as tmp:
        link_tree(Path(tmp))
        args = [arg for package in packages or ["inkface"] for arg in ("-p", package)]
        command = [sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml")]
        env = {**os.environ, "MYPYPATH": ""}
        return subprocess.run(
            [*command, "--cache-dir", str(Path(tmp) / ".mypy_cache"), *args],
            cwd=tmp,
            capture_output=True,
            text=True,
            env=env,
        )


if __name__ == "__main__":
    result = run_mypy(sys.argv[1:])
    sys.stdout.write(result.stdout.replace("inkface/", "inkface/"))
    sys.stderr.write(result.stderr)
    raise SystemExit(result.returncode)
