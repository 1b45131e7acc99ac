"""The sender when the tracker can't keep up: frames it had no time for are ``dropped``
(counted, never "no face"), their stream slots are filled, and a file is still paced in
real time. Assertions are counts and bounds, never wall-clock figures."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from inkface.protocol import dequantise, quantise, read_recording
from inkface.sender._send_pipeline import TrackedFrame, fill_frame
from inkface.sender.capture import open_source
from inkface.sender.daemon import SenderConfig, SenderDaemon, SenderPipeline, SenderStats

STEP = dequantise(np.ones(10, np.uint8)) - dequantise(np.zeros(10, np.uint8))


@pytest.fixture()
def sink() -> Iterator[tuple[str, int]]:
    """A UDP address nobody reads (the kernel keeps the few datagrams of a short run)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    yield sock.getsockname()
    sock.close()


@contextmanager
def _busy_processes(count: int) -> Iterator[None]:
    """``count`` busy-loop processes competing for the CPU while the block runs."""
    procs: list[subprocess.Popen[bytes]] = []
    try:
        for _ in range(count):
            procs.append(subprocess.Popen([sys.executable, "-c", "while True: pass"]))
        yield
    finally:
        for proc in procs:
            proc.kill()
        for proc in procs:
            proc.wait(timeout=10)


def _params(value: float) -> np.ndarray:
    return dequantise(np.full(10, 128, np.uint8)) + value * 8 * STEP


# ---------------------------------------------------------------- the sans-IO core
def test_dropped_frames_are_filled_between_their_neighbours() -> None:
    pipeline = SenderPipeline(30.0, fps=30)
    pipeline.feed(_params(0), True, 0.0, index=0)
    pipeline.feed(_params(3), True, 0.1, index=3)  # 1 and 2 were dropped before tracking
    assert pipeline.filled == 2 and len(pipeline.codes) == 4 and all(pipeline.tracked)
    got = dequantise(np.array(pipeline.codes))
    want = np.array([_params(k) for k in range(4)])
    assert np.all(np.abs(got - want) <= STEP + 1e-9)


def test_a_fill_next_to_a_lost_face_holds_and_the_first_frames_hold_the_first() -> None:
    a, b = TrackedFrame(4, _params(1), True, 1.0), TrackedFrame(6, None, False, 2.0)
    params, tracked, when = fill_frame(a, b, 5)
    assert tracked and params is not None and np.allclose(params, a.params) and when == 1.5
    assert fill_frame(b._replace(number=2), a, 3)[:2] == (None, False)
    pipeline = SenderPipeline(30.0, fps=10)
    for index in range(2, 9):  # 0 and 1 dropped: the stream still starts at source frame 0
        pipeline.feed(_params(1), True, index / 30, index=index)
    assert pipeline.filled == 2 and len(pipeline.codes) == 3  # 9 source frames at 10 fps


def test_stats_count_tracked_fraction_over_the_frames_the_tracker_ran_on() -> None:
    stats = SenderStats(source_frames=100, dropped=40, tracked=57, untracked=3)
    assert stats.tracker_frames == 60 and stats.tracked_fraction == pytest.approx(0.95)
    figures = stats.as_dict()
    assert figures["tracked_fraction"] == 0.95 and figures["untracked"] == 3
    assert SenderStats().tracked_fraction is None


# ---------------------------------------------------------------- the real daemon
class _SlowTracker:
    """The real tracker, made slower than the frame rate (a machine that can't keep up)."""

    def __init__(self, inner: Any, seconds: float) -> None:
        self.inner, self.seconds = inner, seconds

    def update(self, frame: np.ndarray) -> Any:
        time.sleep(self.seconds)
        return self.inner.update(frame)


def _offline_tracked(path: Path) -> tuple[int, int]:
    from inkface.sender.tracker import FaceTracker, TrackerConfig

    tracker = FaceTracker(TrackerConfig())
    with open_source(str(path)) as source:
        results = [bool(tracker.update(frame).tracked) for frame in source]
    return sum(results), len(results)


def _run(path: Path, to: tuple[str, int], record: Path, slow_s: float = 0.0) -> dict[str, Any]:
    daemon = SenderDaemon(SenderConfig(source=str(path), to=to, record=record, realtime=True))
    fps = daemon.source.fps
    if slow_s:
        daemon.tracker = _SlowTracker(daemon.tracker, slow_s)
    started = time.monotonic()
    stats = daemon.run()
    return {"stats": stats, "wall": time.monotonic() - started, "fps": fps}


def _check_counts(run: dict[str, Any], frames: int, record: Path) -> SenderStats:
    stats: SenderStats = run["stats"]
    assert stats.source_frames == frames  # a file source: every frame captured
    assert stats.dropped + stats.tracker_frames == stats.source_frames
    assert stats.filled == stats.dropped  # each dropped frame has its slot in the stream
    assert stats.frames_sent == frames  # so the stream clock keeps source time
    assert run["wall"] >= (frames - 1) / run["fps"] - 0.05  # paced: never faster than real
    recording = read_recording(record)
    assert len(recording) == frames
    return stats


def test_frames_a_slow_tracker_misses_are_dropped_not_untracked(
    short_video: Path, sink: tuple[str, int], tmp_path: Path
) -> None:
    record = tmp_path / "slow.ifp"
    run = _run(short_video, sink, record, slow_s=0.08)  # ~12 frames/s of a 30 fps file
    stats = _check_counts(run, 75, record)
    assert stats.dropped >= 20  # the tracker took fewer than half of them
    assert stats.tracked_fraction is not None and stats.tracked_fraction >= 0.9
    assert read_recording(record).tracked.mean() >= 0.9  # fills aren't "no face"


@pytest.mark.parametrize("clip", ["sample", "liveportrait_d0"])
def test_sender_beside_two_busy_processes(
    clip: str, short_video: Path, sink: tuple[str, int], tmp_path: Path, request: Any
) -> None:
    if clip == "sample":
        path = short_video
    else:
        path = request.getfixturevalue("shared_data") / "video" / f"{clip}.mp4"
    tracked, frames = _offline_tracked(path)
    assert tracked == frames  # offline, the tracker follows the whole clip
    record = tmp_path / f"{clip}.ifp"
    with _busy_processes(2):
        run = _run(path, sink, record)
    stats = _check_counts(run, frames, record)
    assert stats.tracked_fraction is not None and stats.tracked_fraction >= 0.9
    assert read_recording(record).tracked.mean() >= 0.9


def test_frames_queued_at_a_stop_are_counted_as_dropped(
    short_video: Path, sink: tuple[str, int]
) -> None:
    daemon = SenderDaemon(SenderConfig(source=str(short_video), to=sink, realtime=True))
    daemon.tracker = _SlowTracker(daemon.tracker, 0.05)
    stopper = _after(0.8, daemon.stop)
    stats = daemon.run()
    stopper.join()
    assert 0 < stats.source_frames < 75
    assert stats.dropped + stats.tracker_frames == stats.source_frames


def _after(seconds: float, action: Any) -> Any:
    import threading

    timer = threading.Timer(seconds, action)
    timer.start()
    return timer


def test_codes_of_a_fill_are_the_quantised_interpolation() -> None:
    a, b = TrackedFrame(0, _params(0), True, 0.0), TrackedFrame(2, _params(2), True, 0.2)
    params, tracked, when = fill_frame(a, b, 1)
    assert tracked and when == pytest.approx(0.1)
    assert params is not None
    np.testing.assert_array_equal(quantise(params), quantise(_params(1)))
