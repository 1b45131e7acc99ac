"""The wheel: one import name, the art and shaders inside, the painter and tests outside.

Builds the wheel from this checkout (``pip wheel --no-build-isolation``: offline, with
the dev extra's setuptools), installs it into a folder with ``pip --target`` and runs
``python -m inkface`` from there, away from the checkout.
"""

from __future__ import annotations

import email.parser
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_NOT_SOURCE = (".git", ".venv", "build", "dist", "out", "*.egg-info", "__pycache__", ".*_cache")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("setuptools")
    pytest.importorskip("wheel")
    out = tmp_path_factory.mktemp("wheel")
    build = tmp_path_factory.mktemp("build")
    source = build / "source"  # a copy: setuptools keeps stale files in an in-tree build/
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(*_NOT_SOURCE))
    result = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation"]
        + ["-w", str(out), str(source)],
        capture_output=True,
        text=True,
        env={**os.environ, "TMPDIR": str(build)},
    )
    assert result.returncode == 0, result.stderr
    (path,) = out.glob("inkface-*.whl")
    return path


def test_the_wheel_installs_only_inkface(wheel: Path) -> None:
    names = zipfile.ZipFile(wheel).namelist()
    top = {name.split("/")[0] for name in names}
    assert top == {"inkface", f"{wheel.name.split('-')[0]}-{wheel.name.split('-')[1]}.dist-info"}
    for package in ("protocol", "sender", "receiver", "artsets", "commands", "bench"):
        assert f"inkface/{package}/__init__.py" in names
    assert "inkface/__main__.py" in names and "inkface/py.typed" in names
    assert not [name for name in names if "/draw" in name], "the art-set painter is a tool"
    assert not [name for name in names if name.startswith("inkface/tests")]
    for artset in ("ink", "wavy", "blue", "monster", "sketch"):
        assert f"inkface/artsets/{artset}/artset.toml" in names
    assert any(name.startswith("inkface/receiver/shaders/") for name in names)
    assert "inkface/bench/data/blink_labels.json" in names
    assert any(name.endswith(".dist-info/licenses/LICENSE") for name in names)


def test_the_wheel_metadata(wheel: Path) -> None:
    archive = zipfile.ZipFile(wheel)
    (meta_name,) = [n for n in archive.namelist() if n.endswith(".dist-info/METADATA")]
    meta = email.parser.Parser().parsestr(archive.read(meta_name).decode())
    from inkface import __version__

    assert meta["Version"] == __version__
    assert meta["License-Expression"] == "MIT"
    extras = set(meta.get_all("Provides-Extra") or [])
    assert {"sender", "receiver", "window", "all", "dev"} <= extras
    core = [r for r in meta.get_all("Requires-Dist") or [] if "extra ==" not in r]
    assert {r.split(">")[0].split("<")[0].strip() for r in core} == {
        "numpy",
        "msgpack",
        "python-osc",
    }
    assert meta.get_all("Project-URL") and meta.get_all("Classifier")
    entry = archive.read(meta_name.replace("METADATA", "entry_points.txt")).decode()
    assert "inkface = inkface.cli:main" in entry


def test_python_dash_m_inkface_runs_from_the_installed_wheel(wheel: Path, tmp_path: Path) -> None:
    target = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target)]
        + [str(wheel)],
        check=True,
        capture_output=True,
    )
    env = {**os.environ, "PYTHONPATH": str(target)}
    result = subprocess.run(
        [sys.executable, "-m", "inkface", "--help"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    assert "usage: inkface" in result.stdout and "receive" in result.stdout
    where = subprocess.run(
        [sys.executable, "-c", "import inkface.receiver as r; print(r.__file__)"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    assert where.stdout.startswith(str(target)), where.stdout
    # package data is read through the package, not the checkout
    data = subprocess.run(
        [sys.executable, "-c", _READ_PACKAGE_DATA],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
    )
    assert data.returncode == 0, data.stderr
    expected = ["blue", "ink", "monster", "sketch", "wavy", "4", "ok"]
    assert data.stdout.split() == expected, data.stdout


_READ_PACKAGE_DATA = """
from inkface.receiver.artset import installed_artsets, load_artset
from inkface.receiver.gl import _shader
from inkface.bench.tracker import load_blink_labels
print(*installed_artsets())
print(len([_shader(n) for n in ("part.vert", "part.frag", "quad.vert", "quad.frag")]))
load_artset("ink")
assert load_blink_labels()
print("ok")
"""
