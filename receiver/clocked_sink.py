"""A sink on its own thread and its own clock, so that a live render loop never waits on it.

``ClockedSink`` wraps a file-like sink (a video file, a PNG folder, a raw pipe) for the
live receiver. ``write(frame)`` only leaves the frame in a one-frame mailbox and returns;
a writer thread puts one frame into the wrapped sink per slot of the sink's frame rate,
``k / fps`` after the first frame, always the newest frame there is. So:

- a render loop that renders fewer frames than the file's rate (a slow machine, a
  degraded level) gets its frames repeated, and the file keeps real time;
- an encoder that falls behind catches up with the newest frame (frames in between are
  never queued, so memory and latency stay bounded) and the file still gets every slot;
- at ``close()`` the slots up to that moment are filled with the last frame, so the
  file is never shorter than the session.

``repeated`` counts the slots that got a frame already written; ``dropped`` the frames
that were replaced in the mailbox before the writer took them. An error of the wrapped
sink (a full disk) is raised by the next ``write`` or by ``close``.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from .sinks import Sink, SinkError

__all__ = ["ClockedSink"]

Frame = npt.NDArray[np.uint8]

_MAX_CATCH_UP_S = 5.0  # a writer further behind than this skips slots (and says so)


class ClockedSink:
    """The live face of a file sink: a mailbox, a writer thread, a slot clock."""

    def __init__(self, sink: Sink, clock: Callable[[], float] = time.monotonic) -> None:
        self.sink = sink
        self.fps = sink.fps
        self.size = sink.size
        self.description = sink.description
        self.repeated = 0
        self.dropped = 0
        self.skipped_slots = 0
        self.frames_offered = 0
        self._clock = clock
        self._cv = threading.Condition()
        self._latest: Frame | None = None
        self._latest_id = 0
        self._written_id = 0
        self._start: float | None = None
        self._slots = 0
        self._closing: float | None = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="inkface-sink", daemon=True)
        self._thread.start()

    @property
    def frames_written(self) -> int:
        return self._slots

    def write(self, frame: npt.ArrayLike) -> None:
        """Leave ``frame`` for the writer (copied); raises the writer's error, if any."""
        array = np.array(frame, dtype=np.uint8, copy=True)
        with self._cv:
            if self._error is not None:
                raise self._error
            if self._start is None:
                self._start = self._clock()
            if self._latest_id > self._written_id:
                self.dropped += 1
            self._latest = array
            self._latest_id += 1
            self.frames_offered += 1
            self._cv.notify()

    def close(self, until: float | None = None) -> None:
        """Fill the slots up to ``until`` (default now; the clock's time), finish the
        wrapped sink; raises its error, if any."""
        self._finish(self._clock() if until is None else until)
        if self._error is not None:
            self.sink.abort()
            raise self._error
        self.sink.close()

    def abort(self) -> None:
        self._finish(None)
        self.sink.abort()

    def _finish(self, until: float | None) -> None:
        with self._cv:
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
                if self._closing is not None and self._closing < 0:
                    return None
                if self._start is not None and self._latest is not None:
                    due = self._start + self._slots / self.fps
                    now = self._clock()
                    if self._closing is not None and due >= self._closing:
                        return None
                    if now - due > _MAX_CATCH_UP_S:  # far behind: jump, keep real time
                        skip = int((now - due) * self.fps)
                        self._slots += skip
                        self.skipped_slots += skip
                        continue
                    if due <= now or self._closing is not None:
                        repeat = int(self._latest_id == self._written_id)
                        self._written_id = self._latest_id
                        return self._latest, repeat
                    self._cv.wait(due - now)
                else:
                    self._cv.wait(0.1 if self._closing is None else 0.0)
                    if self._closing is not None and self._latest is None:
                        return None


def _wrapped(sink: ClockedSink, error: BaseException) -> SinkError:
    result = SinkError(f"{sink.description}: {error}")
    result.__cause__ = error
    return result


def is_clockable(sink: Any) -> bool:
    """Whether a live loop should put this sink behind a ClockedSink (files and pipes)."""
    from .sinks import FolderSink, RawSink, VideoSink

    return isinstance(sink, VideoSink | FolderSink | RawSink)
