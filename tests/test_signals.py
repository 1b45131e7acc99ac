"""A SIGTERM swallowed where it was first raised (PyAV calling our file object from C
swallows exceptions) is raised again at the next ``raise_if_interrupted``."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest

from inkface._signals import Terminated, interrupt_on_signals, raise_if_interrupted


def test_a_swallowed_sigterm_is_raised_again_at_the_next_check() -> None:
    with interrupt_on_signals():
        raise_if_interrupted()  # nothing yet
        try:  # what a C callback that swallows exceptions does
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1.0)
        except Terminated:
            pass
        with pytest.raises(Terminated):
            raise_if_interrupted()
    raise_if_interrupted()  # outside the block: forgotten, nothing raised


def test_a_second_signal_does_not_cut_the_clean_up_short() -> None:
    with pytest.raises(Terminated), interrupt_on_signals():
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1.0)
        except Terminated:
            os.kill(os.getpid(), signal.SIGTERM)  # ignored while the first unwinds
            time.sleep(0.2)
            raise


def test_a_signal_inside_the_encoders_file_write_waits_until_the_write_is_done(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """PyAV calls ``GuardedFile.write`` from C, which swallows exceptions: the signal is
    sent again until it lands outside, so the write completes and then it raises."""
    from inkface.protocol import GuardedFile, SpaceReserve

    real_write = os.write
    writes: list[int] = []

    def write_hit_by_a_signal(fd: int, data: bytes) -> int:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.15)  # the handler runs here, inside GuardedFile.write
        writes.append(len(data))
        return real_write(fd, data)

    target = tmp_path / "out.bin"
    fd = os.open(target, os.O_WRONLY | os.O_CREAT, 0o644)
    reserve = SpaceReserve(target)
    try:
        with pytest.raises(Terminated), interrupt_on_signals():
            monkeypatch.setattr(os, "write", write_hit_by_a_signal)
            try:
                GuardedFile(fd, reserve).write(b"x" * 1000)
            finally:
                monkeypatch.setattr(os, "write", real_write)
            time.sleep(2.0)  # the signal, sent again, lands here
    finally:
        os.close(fd)
        reserve.release()
    assert writes == [1000] and target.stat().st_size == 1000
