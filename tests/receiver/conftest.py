"""Receiver fixtures: a generated art set (no bundled art needed) and a private cache.

``tiny_artset_path`` writes ``receiver.synthetic.make_tiny_artset`` once per session
(256x256 canvas, 4 mouths, 3 eyes, 2 heads); ``tiny_artset`` is it loaded. Outside
pytest, call ``receiver.synthetic.make_tiny_artset(folder)`` directly.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from inkface import cli
from inkface.receiver.artset import ArtSet, load_artset
from inkface.receiver.synthetic import make_tiny_artset


@pytest.fixture(scope="session", autouse=True)
def _private_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """Warp tables are cached under a session temp folder, never in ~/.cache."""
    folder = tmp_path_factory.mktemp("xdg-cache")
    old = os.environ.get("XDG_CACHE_HOME")
    os.environ["XDG_CACHE_HOME"] = str(folder)
    yield folder
    if old is None:
        os.environ.pop("XDG_CACHE_HOME", None)
    else:
        os.environ["XDG_CACHE_HOME"] = old


@pytest.fixture(scope="session")
def tiny_artset_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Folder of a small valid generated art set named "tiny" (do not modify it)."""
    return make_tiny_artset(tmp_path_factory.mktemp("artsets") / "tiny")


@pytest.fixture(scope="session")
def tiny_bench_morph(tiny_artset_path: Path) -> dict[str, Any]:
    """``inkface bench morph --json`` on the tiny set, run once for every test that reads
    it (its dense step is the slow part: the set has no correspondence.npz)."""
    argv = ["bench", "morph", "--json", "--frames", "2", "--queries", "200"]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert cli.main([*argv, "--artset", str(tiny_artset_path)]) == 0
    result: dict[str, Any] = json.loads(out.getvalue())
    return result


@pytest.fixture(scope="session")
def tiny_artset(tiny_artset_path: Path) -> ArtSet:
    """The generated art set, loaded."""
    return load_artset(tiny_artset_path)
