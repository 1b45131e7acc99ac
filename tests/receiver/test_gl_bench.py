"""``inkface bench render``: its figures are there and sane (not a timed test, except -m slow)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from inkface import cli

pytest.importorskip("moderngl")

KEYS = {
    "width",
    "height",
    "frames",
    "gl_ms_per_frame",
    "gl_ms_per_frame_p95",
    "cpu_reference_ms_per_frame",
    "speedup",
    "mean_abs_diff_vs_reference",
}


def _bench(capsys: pytest.CaptureFixture[str], *words: str) -> dict[str, object]:
    assert cli.main(["bench", "render", "--json", *words]) == 0
    result: dict[str, object] = json.loads(capsys.readouterr().out)
    return result


def test_bench_render_json(tiny_artset_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    result = _bench(
        capsys, "--artset", str(tiny_artset_path), "--frames", "200", "--reference-frames", "1"
    )
    assert set(result) >= KEYS
    assert (result["width"], result["height"], result["frames"]) == (640, 480, 200)
    assert 0 < float(result["gl_ms_per_frame"]) <= float(result["gl_ms_per_frame_p95"])  # type: ignore[arg-type]
    assert float(result["mean_abs_diff_vs_reference"]) <= 2.0  # type: ignore[arg-type]
    assert set(result["breakdown_ms"]) == {"cpu", "upload", "draw", "readback"}  # type: ignore[arg-type]
    assert result["artset_source"] == "given"


@pytest.mark.slow
def test_bench_render_meets_the_target(capsys: pytest.CaptureFixture[str]) -> None:
    """The issue's target on a 2-core llvmpipe machine: <= 8 ms per 640x480 frame."""
    result = _bench(capsys)
    assert float(result["mean_abs_diff_vs_reference"]) <= 2.0  # type: ignore[arg-type]
    assert float(result["gl_ms_per_frame"]) <= 8.0, result  # type: ignore[arg-type]
