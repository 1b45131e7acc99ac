"""ClockedSink: a live loop's file sink on its own thread, one frame per slot of the file's
rate, the newest frame repeated when the loop renders fewer."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import av
import numpy as np
import pytest

from inkface.receiver.clocked_sink import ClockedSink
from inkface.receiver.sinks import NullSink, Sink, SinkError, VideoSink

SIZE = (64, 48)


def _frame(value: int) -> np.ndarray:
    return np.full((SIZE[1], SIZE[0], 3), value, np.uint8)


class _Recorder(Sink):
    """Keeps the first pixel of every frame written (and can be told to be slow)."""

    description = "recorder"

    def __init__(self, fps: float, delay_s: float = 0.0) -> None:
        super().__init__(SIZE, fps)
        self.values: list[int] = []
        self.delay_s = delay_s

    def _write(self, rgb: np.ndarray) -> None:
        time.sleep(self.delay_s)
        self.values.append(int(rgb[0, 0, 0]))

    def _hold(self) -> None:  # a repeat: cheap, the same frame again
        self.values.append(self.values[-1])


class _Clock:
    def __init__(self) -> None:
        self.now = 100.0
        self.lock = threading.Lock()

    def __call__(self) -> float:
        with self.lock:
            return self.now

    def advance(self, seconds: float) -> None:
        with self.lock:
            self.now += seconds


def test_every_slot_gets_the_newest_frame_and_repeats_are_counted() -> None:
    clock = _Clock()
    inner = _Recorder(fps=10.0)
    sink = ClockedSink(inner, clock=clock)
    sink.write(_frame(1))  # slot 0 at t = 100.0
    clock.advance(0.35)  # slots 0..3 are due; only frame 1 exists
    time.sleep(0.3)
    sink.write(_frame(2))
    clock.advance(0.3)  # slots 4..6
    time.sleep(0.3)
    sink.close(until=101.0)  # a one-second session at 10 fps: ten slots
    assert inner.values == [1, 1, 1, 1, 2, 2, 2, 2, 2, 2]
    assert sink.frames_written == 10 and sink.repeated == 8
    assert inner.closed


def test_a_slow_encoder_never_holds_up_the_writer_and_the_file_keeps_real_time(
    tmp_path: Path,
) -> None:
    inner = _Recorder(fps=30.0, delay_s=0.05)  # 20 frames/s at most: slower than 30 fps
    sink = ClockedSink(inner)
    writes = []
    for value in range(60):  # a second of frames at 60 fps: never waits on the encoder
        t0 = time.perf_counter()
        sink.write(_frame(value))
        writes.append(time.perf_counter() - t0)
        time.sleep(1 / 60)
    assert sink._start is not None
    session = time.monotonic() - sink._start
    sink.close()
    assert max(writes) < 0.04  # a mailbox, not the encoder's pace
    # every slot of the session, caught up at the end
    assert abs(sink.frames_written - session * 30.0) <= 1.0
    assert sink.dropped > 0  # frames replaced in the mailbox before the writer took them
    assert inner.values == sorted(inner.values)  # newest first, never out of order


def test_a_video_file_lasts_as_long_as_the_session(tmp_path: Path) -> None:
    out = tmp_path / "live.mp4"
    sink = ClockedSink(VideoSink(out, SIZE, 30.0, live=True))
    started = time.monotonic()
    for value in range(5):  # five frames in 1 s, a 1.5 s session: a receiver at ~4 fps
        sink.write(_frame(40 * value))
        time.sleep(0.2)
    sink.close(until=started + 1.5)
    assert sink.frames_written == 45 and sink.repeated == 40
    with av.open(str(out)) as container:
        stream = container.streams.video[0]
        decoded = list(container.decode(video=0))
        seconds = float(container.duration) / av.time_base
    # a repeat lengthens the frame instead of encoding it again: the five frames at their
    # slots, and the last one once more at the last slot, so the file ends with the session
    assert [frame.pts * frame.time_base * 30 for frame in decoded][-1] == 44
    assert len(decoded) == 6 and stream.width == SIZE[0]
    assert abs(seconds - 1.5) <= 1 / 30 + 1e-6


def test_an_error_of_the_wrapped_sink_reaches_the_next_write() -> None:
    class Failing(NullSink):
        def _write(self, rgb: np.ndarray) -> None:
            raise SinkError("disk full: out.mp4")

    sink = ClockedSink(Failing(SIZE, 30.0))
    sink.write(_frame(0))
    deadline = time.monotonic() + 5
    with pytest.raises(SinkError, match="disk full: out.mp4"):  # noqa: PT012
        while time.monotonic() < deadline:
            sink.write(_frame(1))
            time.sleep(0.01)
    sink.abort()


def test_the_end_of_a_session_learnt_a_little_late_still_ends_the_file_there() -> None:
    clock = _Clock()
    inner = _Recorder(fps=10.0)
    sink = ClockedSink(inner, clock=clock, lag_s=0.25)
    sink.write(_frame(1))
    for _ in range(20):  # two seconds pass; the writer keeps 0.25 s behind
        clock.advance(0.1)
        time.sleep(0.02)
    sink.end_at(101.9)  # the last frame came 0.1 s ago
    time.sleep(0.2)
    sink.close()
    assert sink.frames_written == 19 and inner.values == [1] * 19


def test_a_reader_that_went_away_is_a_stop_not_a_failure() -> None:
    import io

    from inkface.receiver.sinks import RawSink, SinkClosed

    class Gone(io.RawIOBase):
        def writable(self) -> bool:
            return True

        def write(self, data: object) -> int:
            raise BrokenPipeError(32, "Broken pipe")

    sink = ClockedSink(RawSink(SIZE, 30.0, stream=Gone()))  # type: ignore[arg-type]
    deadline = time.monotonic() + 5
    with pytest.raises(SinkClosed):  # noqa: PT012
        while time.monotonic() < deadline:
            sink.write(_frame(1))
            time.sleep(0.02)
    sink.close()  # quietly: the loop that saw SinkClosed stops
