"""Every file an inkface command reads is bounded (issue 22): devices, FIFOs, huge files.

Each case was unbounded before: ``/dev/zero`` read until MemoryError (``play --stdout``
grew to 4.2 GB in 8 s), and a FIFO blocked forever. Now each is one line and exit 2,
from ``protocol.read_input`` with the reader's limit.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from cli_run import main_within

from inkface.cli import main
from inkface.protocol import NEUTRAL, Recording, write_recording


@pytest.fixture()
def rec(tmp_path: Path) -> Path:
    path = tmp_path / "rec.ifp"
    write_recording(path, Recording.from_parameters(30.0, np.tile(NEUTRAL, (3, 1))))
    return path


def _argv(case: str, rec: Path, special: str) -> list[str]:
    return {
        "receive": ["receive", special, "--artset", "ink", "--sink", "null"],
        "play": ["play", special, "--stdout", "--speed", "0"],
        "play key": ["play", str(rec), "--to", "127.0.0.1:9", "--key-file", special],
        "receive key": ["receive", "--listen", "127.0.0.1:0", "--artset", "ink", "--sink",
                        "null", "--key-file", special],
    }[case]  # fmt: skip


@pytest.mark.parametrize("case", ["receive", "play", "play key", "receive key"])
@pytest.mark.parametrize("kind", ["device", "fifo"])
def test_a_device_or_fifo_is_one_line_and_exit_2(
    case: str, kind: str, rec: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    special = "/dev/zero"
    if kind == "fifo":
        special = str(tmp_path / "pipe")
        os.mkfifo(special)
    what, limit = ("key file", "64 KiB") if "key" in case else ("recording", "64 MiB")
    described = "a character device" if kind == "device" else "a FIFO (named pipe)"
    assert main_within(30, _argv(case, rec, special)) == 2
    captured = capsys.readouterr()
    assert captured.err == (
        f"inkface: error: {what} {special} is {described}, not a regular file: "
        f"a {what} is read only from a regular file of at most {limit}\n"
    )
    assert captured.out == ""


def test_a_key_file_over_its_limit_is_refused(
    rec: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    key = tmp_path / "key"
    key.write_bytes(b"k" * (64 * 1024 + 1))
    assert main(["play", str(rec), "--to", "127.0.0.1:9", "--key-file", str(key)]) == 2
    assert capsys.readouterr().err == (
        f"inkface: error: key file {key} is 65537 bytes, the limit for a key file is 64 KiB\n"
    )
