"""Shared fixtures. This is the only place where tests create a GL context."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# The benchmarks find the real data only through --data-dir or INKFACE_SHARED_DATA
# (inkface.shared_data); the tests' copy lies beside the checkout (as CI has it).
if not os.environ.get("INKFACE_SHARED_DATA") and (REPO.parent / "shared" / "data").is_dir():
    os.environ["INKFACE_SHARED_DATA"] = str(REPO.parent / "shared" / "data")
SHARED_DATA = Path(os.environ.get("INKFACE_SHARED_DATA", REPO.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """../shared/data (real videos, landmarks, .fap files, third-party art); skip if absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared test data not found at {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture(scope="session")
def gl_context_session() -> Iterator[object]:
    moderngl = pytest.importorskip("moderngl")
    try:
        ctx = moderngl.create_context(standalone=True, backend="egl")
    except Exception as error:  # noqa: BLE001 - no EGL here is a skip, not a failure
        pytest.skip(f"no EGL context: {error}")
    yield ctx
    ctx.release()


@pytest.fixture()
def gl_context(gl_context_session: object) -> Iterator[object]:
    """A real (software or GPU) GL context; asserts no GL error before and after."""
    ctx = gl_context_session
    assert ctx.error == "GL_NO_ERROR"  # type: ignore[attr-defined]
    yield ctx
    assert ctx.error == "GL_NO_ERROR"  # type: ignore[attr-defined]
