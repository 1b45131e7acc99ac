"""System-test fixtures: a generated art set, a short sample video, recordings, a private cache.

Everything is made by the project's own code (no bundled art or video needed).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest
from syshelpers import truth_recording

from inkface import sample_video
from inkface.protocol import write_recording
from inkface.receiver.synthetic import make_tiny_artset


@pytest.fixture(scope="session")
def system_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """XDG_CACHE_HOME for daemons started by these tests (warp tables, tracked clips)."""
    folder = tmp_path_factory.mktemp("system-cache")
    old = os.environ.get("XDG_CACHE_HOME")
    os.environ["XDG_CACHE_HOME"] = str(folder)
    yield folder
    if old is None:
        os.environ.pop("XDG_CACHE_HOME", None)
    else:
        os.environ["XDG_CACHE_HOME"] = old


@pytest.fixture(scope="session")
def artset_path(tmp_path_factory: pytest.TempPathFactory, system_cache: Path) -> Path:
    """A small generated art set (receiver.synthetic)."""
    return make_tiny_artset(tmp_path_factory.mktemp("system-artsets") / "tiny")


@pytest.fixture(scope="session")
def short_video(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The first 2.5 s of the built-in sample face video (75 frames at 30 fps)."""
    path = tmp_path_factory.mktemp("sample") / "sample.mp4"
    return sample_video.write_sample_video(path, seconds=2.5)


@pytest.fixture(scope="session")
def truth_ifp(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("recordings") / "truth.ifp"
    write_recording(path, truth_recording())
    return path


@pytest.fixture()
def renderer_factory(gl_context: object, artset_path: Path) -> Iterator[object]:
    """make(size) -> a GL Renderer of the generated art set on the test GL context."""
    from inkface.receiver.artset import load_artset
    from inkface.receiver.gl import Renderer

    made: list[Renderer] = []
    artset = load_artset(artset_path)

    def make(size: tuple[int, int] = (160, 120)) -> Renderer:
        renderer = Renderer(gl_context, artset, size=size)  # type: ignore[arg-type]
        made.append(renderer)
        return renderer

    yield make
    for renderer in made:
        renderer.release()
