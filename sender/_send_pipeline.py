"""The sender's sans-IO core: tracked source frames in, datagrams out.

This file knows decimation, filling the slots of frames dropped before tracking, and the
encoder's order of work; it knows nothing about threads, sockets or the clock (every time
is passed in).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from inkface.sender import wire

__all__ = ["SenderPipeline", "TrackedFrame", "fill_frame"]

FloatArray = npt.NDArray[np.float64]


class SenderPipeline:
    """Measurements at the source rate -> datagrams at the stream rate (sans-IO).

    ``feed(params, tracked, capture_time, index=i)``: params (10,) physical (ignored when
    not tracked), capture_time in seconds on the clock the receiver compares with
    (``time.time()`` for one-host latency), ``index`` the source frame's number. Returns
    the datagrams to send now. Source frames missing before ``index`` (dropped before
    tracking) are fed first, filled from their neighbours (``fill_frame``; counted in
    ``filled``), so the stream has a frame for every source frame and its clock keeps
    source time.
    ``vmc``: a ``sender.wire.VmcEncoder`` that makes VMC bundles instead of our stream
    (``--output vmc``), after the same decimation.
    """

    def __init__(
        self,
        source_fps: float,
        fps: int = 30,
        fmt: str = "ours",
        key: bytes | None = None,
        clock: Callable[[], float] | None = None,
        link_baud: float | None = None,
        key_interval: int | None = None,
        *,
        vmc: wire.VmcEncoder | None = None,
    ) -> None:
        self.factor = max(1, int(round(source_fps / fps)))
        self.source_fps = float(source_fps)
        self.fps = source_fps / self.factor
        self._decimator = wire.make_decimator(self.factor)
        self._vmc = vmc  # given: VMC bundles instead of our stream (fmt, key, ... unused)
        self._encoder: wire.Encoder = vmc or wire.make_encoder(
            self.fps, fmt, key, clock=clock, link_baud=link_baud, keys=key_interval
        )
        self.codes: list[npt.NDArray[np.uint8]] = []
        self.tracked: list[bool] = []
        self.filled = 0
        self._last: TrackedFrame | None = None

    @property
    def frames_sent(self) -> int:
        """Stream frames sent (VMC: the tracked ones, one Apply each)."""
        return len(self.codes) if self._vmc is None else self._vmc.frames_sent

    def feed(
        self,
        params: FloatArray | None,
        tracked: bool,
        capture_time: float,
        *,
        index: int | None = None,
    ) -> list[bytes]:
        frames: list[wire.Frame] = []
        if index is not None:
            frames = self._gap(TrackedFrame(index, params, tracked, capture_time))
        frames.append((params, tracked, capture_time))
        datagrams: list[bytes] = []
        for frame in frames:
            datagrams.extend(self._encode(self._decimator.push(*frame)))
        return datagrams

    def _gap(self, current: TrackedFrame) -> list[wire.Frame]:
        """The source frames missing between the last one fed and ``current``, filled."""
        last, self._last = self._last, current
        if last is None:  # frames dropped before the first one: they hold it
            earlier = current.time - (current.number + 1) / self.source_fps
            last = TrackedFrame(-1, current.params, current.tracked, earlier)
        missing = range(last.number + 1, current.number)
        self.filled += len(missing)
        return [fill_frame(last, current, i) for i in missing]

    def _encode(self, frames: list[wire.Frame]) -> list[bytes]:
        datagrams: list[bytes] = []
        for frame_params, frame_tracked, frame_time in frames:
            codes, sent = self._encoder.encode(frame_params, frame_tracked, frame_time)
            self.codes.append(codes)
            self.tracked.append(frame_tracked)
            datagrams.extend(sent)
        return datagrams

    def flush(self, now: float) -> list[bytes]:
        datagrams = self._encode(self._decimator.flush())
        datagrams.extend(self._encoder.flush(now))
        return datagrams


class TrackedFrame(NamedTuple):
    """A source frame as tracked: its number, parameters (None: no face), time."""

    number: int
    params: FloatArray | None
    tracked: bool
    time: float


def fill_frame(before: TrackedFrame, after: TrackedFrame, number: int) -> wire.Frame:
    """Source frame ``number`` (dropped before tracking, between ``before`` and ``after``)
    as the stream sends it: interpolated when both neighbours have a face, a hold of
    ``before`` when only it has one, else no face; its time interpolated."""
    u = (number - before.number) / (after.number - before.number)
    when = before.time + u * (after.time - before.time)
    if before.params is None or not before.tracked:
        return None, False, when
    if after.params is None or not after.tracked:
        return before.params, True, when
    return before.params + u * (after.params - before.params), True, when
