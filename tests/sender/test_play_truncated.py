"""`inkface play` of a truncated recording plays its whole frames and says so."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

from inkface.cli import main
from inkface.protocol import Recording, RecordingDecoder, write_recording


def test_truncated_recording_plays_whole_frames_and_warns(
    tmp_path: Path, capsysbinary: pytest.CaptureFixture[bytes], caplog: pytest.LogCaptureFixture
) -> None:
    codes = np.tile(np.arange(10, dtype=np.uint8) * 20, (30, 1))
    path = tmp_path / "rec.ifp"
    write_recording(path, Recording(30.0, codes, np.ones(30, dtype=bool), {}))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) * 2 // 3])
    with caplog.at_level(logging.WARNING):
        assert main(["play", str(path), "--stdout", "--speed", "0"]) == 0
    assert "ended early" in caplog.text
    decoder = RecordingDecoder()
    items = decoder.feed(capsysbinary.readouterr().out)
    assert 5 < sum(1 for item in items if hasattr(item, "tracked")) < 30
