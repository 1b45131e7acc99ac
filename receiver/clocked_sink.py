"""A sink on its own thread and its own clock, so that a live render loop never waits on it.

``ClockedSink`` wraps a file-like sink (a video file, a PNG folder, a raw pipe) for the
live receiver. ``write(frame)`` only notes the frame with the time it came and returns;
a writer thread puts one frame into the wrapped sink per slot of the sink's frame rate,
slot ``k`` at ``k / fps`` after the first frame, and gives each slot the frame that was
the newest at the slot's time. So:

- a render loop that renders fewer frames than the file's rate (a slow machine, a
  degraded level) gets its frames repeated, and the file keeps real time;
- a repeat is ``Sink.hold()``: a video file lengthens the frame instead of encoding it
  again, a PNG folder writes the same bytes, so repeats cost next to nothing;
- an encoder that falls behind catches up slot by slot (frames that no slot shows are
  let go at once, so memory stays bounded) and the file still gets every slot;
- the writer stays ``lag_s`` behind the clock, so that ``end_at(t)`` for a moment just
  past (the last frame of a stream, learnt a little late) still ends the file there;
- at ``close()`` the slots up to that moment are filled with the last frame, so the
  file is never shorter than the session.

A sink that shows frames as they come (``Sink.realtime``: the virtual camera) gets no
lag (``lag_s`` 0 by default): a camera in a call wants the newest frame now, and its
steady rate, more than a moment of grace at the end.

``repeated`` counts the slots that held a frame already written; ``dropped`` the frames
that no slot showed (several renders within one slot). An error of the wrapped sink (a
full disk) is raised by the next ``write`` or by ``close``.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from inkface.receiver.sinks import (
    FolderSink,
    RawSink,
    Sink,
    SinkClosed,
    SinkError,
    VideoSink,
)

__all__ = ["ClockedSink", "is_clockable"]

Frame = npt.NDArray[np.uint8]

LAG_S = 0.25  # the writer's distance behind the clock (s): the frames of this long are kept
MAX_FRAMES = 32  # frames kept for the writer at most (an encoder far behind loses the oldest)


class ClockedSink:
    """The live face of a file sink: timed frames, a writer thread, a slot clock."""

    def __init__(
        self, sink: Sink, clock: Callable[[], float] = time.monotonic, lag_s: float | None = None
    ) -> None:
        self.sink = sink
        self.fps = sink.fps
        self.size = sink.size
        self.description = sink.description
        self.lag_s = (0.0 if sink.realtime else LAG_S) if lag_s is None else lag_s
        self.repeated = 0
        self.dropped = 0
        self.frames_offered = 0
        self._clock = clock
        self._cv = threading.Condition()
        self._frames: deque[tuple[float, int, Frame]] = deque()  # (time, number, frame)
        self._written_number = 0
        self._start: float | None = None
        self._slots = 0
        self._closing: float | None = None
        self._until: float | None = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="inkface-sink", daemon=True)
        self._thread.start()

    @property
    def frames_written(self) -> int:
        return self._slots

    def write(self, frame: npt.ArrayLike) -> None:
        """Note ``frame`` (copied) as the newest from now on; raises the writer's error."""
        array = np.array(frame, dtype=np.uint8, copy=True)
        now = self._clock()
        with self._cv:
            if self._error is not None:
                raise self._error
            if self._start is None:
                self._start = now
            self.frames_offered += 1
            self._frames.append((now, self.frames_offered, array))
            if len(self._frames) > MAX_FRAMES:
                _, number, _ = self._frames.popleft()
                self.dropped += int(number > self._written_number)
            self._cv.notify()

    def end_at(self, until: float) -> None:
        """The session ends at ``until`` (the clock's time): no slot from then on is written,
        even before ``close()`` comes."""
        with self._cv:
            self._until = until if self._until is None else min(self._until, until)
            self._cv.notify()

    def close(self, until: float | None = None) -> None:
        """Fill the slots up to ``until`` (default now; the clock's time), finish the
        wrapped sink; raises its error, if any."""
        self._finish(self._clock() if until is None else until)
        if isinstance(self._error, SinkClosed):  # the reader left: a stop, not a failure
            self.sink.close()
            return
        if self._error is not None:
            self.sink.abort()
            raise self._error
        self.sink.close()

    def abort(self) -> None:
        self._finish(None)
        self.sink.abort()

    def _finish(self, until: float | None) -> None:
        with self._cv:
            if until is not None and self._until is not None:
                until = min(until, self._until)
            self._closing = until if until is not None else -1.0
            self._cv.notify()
        self._thread.join()

    # -- the writer thread ---------------------------------------------------------------
    def _run(self) -> None:
        try:
            while True:
                job = self._next_slot()
                if job is None:
                    return
                frame, repeat = job
                if repeat:
                    self.sink.hold()
                else:
                    self.sink.write(frame)
                with self._cv:
                    self._slots += 1
                    self.repeated += repeat
        except BaseException as error:  # noqa: BLE001 - raised in the render loop
            with self._cv:
                self._error = error if isinstance(error, SinkError) else _wrapped(self, error)

    def _next_slot(self) -> tuple[Frame, int] | None:
        """Wait for the next slot; the frame for it and 1 if it repeats; None when done."""
        with self._cv:
            while True:
                closing = self._closing
                if closing is not None and (closing < 0 or self._start is None):
                    return None
                if self._start is None:
                    self._cv.wait(0.1)
                    continue
                due = self._start + self._slots / self.fps
                end = closing if closing is not None else self._until
                if end is not None and due >= end:
                    if closing is not None:
                        return None
                    self._cv.wait(0.1)  # the session has ended: only close() is left
                    continue
                wait = due + self.lag_s - self._clock()
                if closing is None and wait > 0:
                    self._cv.wait(wait)
                    continue
                return self._frame_at(due)

    def _frame_at(self, due: float) -> tuple[Frame, int]:
        """The newest frame at ``due`` (the first frame for slot 0); older ones let go."""
        frames = self._frames
        while len(frames) > 1 and frames[1][0] <= due:
            dropped = frames.popleft()
            if dropped[1] > self._written_number:
                self.dropped += 1
        _, number, frame = frames[0]
        repeat = int(number == self._written_number)
        self._written_number = number
        return frame, repeat


def _wrapped(sink: ClockedSink, error: BaseException) -> SinkError:
    result = SinkError(f"{sink.description}: {error}")
    result.__cause__ = error
    return result


def is_clockable(sink: Any) -> bool:
    """Whether a live loop should put this sink behind a ClockedSink (files, pipes, the
    virtual camera)."""
    from inkface.receiver.virtualcam import VirtualCameraSink

    return isinstance(sink, VideoSink | FolderSink | RawSink | VirtualCameraSink)
