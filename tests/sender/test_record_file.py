"""``send --record``'s file (issue 22): written as it goes, readable after a kill at any
flush, one-line errors naming it, a full disk keeping what was flushed."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from inkface.protocol import FileError, Recording, read_recording, recording_bytes
from inkface.sender._record import RecordFile

CODES = np.random.default_rng(3).integers(0, 256, (90, 10), dtype=np.uint8)
TRACKED = np.arange(90) % 7 != 0


def test_flushed_frames_read_back_before_the_end_and_the_whole_file_after(tmp_path: Path) -> None:
    path = tmp_path / "r.ifp"
    record = RecordFile(path, 30.0, {"tool": "test"})
    for i in range(60):
        record.frame(CODES[i], bool(TRACKED[i]))
    record.flush()  # what a SIGKILL now would leave
    for i in range(60, 90):
        record.frame(CODES[i], bool(TRACKED[i]))
    early = read_recording(path)
    assert early.truncated and len(early) == 60
    assert (early.codes == CODES[:60]).all() and (early.tracked == TRACKED[:60]).all()
    record.close()
    whole = Recording(fps=30.0, codes=CODES, tracked=TRACKED, metadata={"tool": "test"})
    assert path.read_bytes() == recording_bytes(whole)  # the same bytes as write_recording


def test_discard_leaves_nothing(tmp_path: Path) -> None:
    record = RecordFile(tmp_path / "r.ifp", 30.0)
    record.discard()
    assert os.listdir(tmp_path) == []


def test_a_full_disk_keeps_what_was_flushed_and_names_the_recording(tmp_path: Path) -> None:
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs to fill needs root")
    small = tmp_path / "small"
    small.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=16k", "tmpfs", str(small)],
                             capture_output=True, text=True, check=False)  # fmt: skip
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.strip()}")
    try:
        path = small / "r.ifp"
        record = RecordFile(path, 30.0)
        with pytest.raises(FileError) as info:
            for i in range(100_000):
                record.frame(CODES[i % 90], True)
                if i % 30 == 29:
                    record.flush()
        assert str(info.value) == f"cannot write recording {path}: No space left on device"
        record.close()  # given up: nothing more to do, no second error
        kept = read_recording(path)
        assert kept.truncated and len(kept) >= 30
    finally:
        subprocess.run(["umount", "-l", str(small)], check=False)
