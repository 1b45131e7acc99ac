"""The browser receiver's server core, sans-IO: frame packing, per-viewer bounded queues,
the viewers' reports, the token, and a recording's pacing.

This file knows the /stream frame layout (docs/web.md, "The stream") and who gets which
frame; it knows nothing about sockets, HTTP or asyncio, and never reads a clock: times
come in as arguments (seconds, or ms on a wall clock where it says so).
"""

from __future__ import annotations

import hmac
import math
import struct
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from inkface.protocol import PARAM_COUNT, InkfaceError

__all__ = [
    "FRAME",
    "FRAME_VERSION",
    "MAX_VIEWERS",
    "QUEUE_FRAMES",
    "REPORT_KEYS",
    "Hub",
    "RecordingPacer",
    "StatsBoard",
    "ViewerQueue",
    "WebError",
    "WebFrame",
    "pack_frame",
    "token_matches",
    "unpack_frame",
]

FRAME = struct.Struct("<B10sIII")
"""flags, codes, seq, media time (0.1 ms ticks), stamp (ms since the server's epoch)."""
FRAME_VERSION = 1
MEDIA_TICKS_PER_S = 10_000
QUEUE_FRAMES = 64
"""Frames a viewer may fall behind before its oldest are dropped (~2 s at 30 fps)."""
MAX_VIEWERS = 64
"""Viewers at once; more are refused (each has a queue and a sending task)."""
REPORT_KEYS = ("frames_received", "frames_drawn", "fps", "latency_ms_p95", "frames_dropped")
_TRACKED, _RESTART = 0x01, 0x02


class WebError(InkfaceError):
    """A bad frame, report or option of the browser receiver (names what and why)."""


@dataclass(frozen=True, slots=True)
class WebFrame:
    """One frame as /stream carries it.

    codes: the ten quantised parameters. seq: the server's relay counter (contiguous, so
    a viewer sees what it missed). media_s: the frame's place on the sender's timeline.
    stamp_ms: the sender's capture time, ms since the server's epoch (its wall clock).
    restart: the sender's timeline started again (the page resets its playout).
    """

    codes: tuple[int, ...]
    tracked: bool
    seq: int
    media_s: float
    stamp_ms: float
    restart: bool = False


def pack_frame(frame: WebFrame) -> bytes:
    """The 23 bytes of ``frame``; the times wrap (media after ~5 days, stamps ~49)."""
    if len(frame.codes) != PARAM_COUNT or not all(0 <= c <= 255 for c in frame.codes):
        raise WebError(f"frame codes {frame.codes!r}: expected {PARAM_COUNT} values 0..255")
    flags = FRAME_VERSION << 6 | (_TRACKED if frame.tracked else 0)
    flags |= _RESTART if frame.restart else 0
    media = round(frame.media_s * MEDIA_TICKS_PER_S) & 0xFFFFFFFF
    stamp = round(frame.stamp_ms) & 0xFFFFFFFF
    return FRAME.pack(flags, bytes(frame.codes), frame.seq & 0xFFFFFFFF, media, stamp)


def unpack_frame(data: bytes) -> WebFrame:
    """The frame in ``data`` (times as sent, not unwrapped); WebError if it is not one."""
    if len(data) != FRAME.size:
        raise WebError(f"frame is {len(data)} bytes, a frame is {FRAME.size}")
    flags, codes, seq, media, stamp = FRAME.unpack(data)
    if flags >> 6 != FRAME_VERSION or flags & 0x3C:
        raise WebError(f"frame flags {flags:#04x}: version {flags >> 6}, expected {FRAME_VERSION}")
    return WebFrame(
        tuple(codes), bool(flags & _TRACKED), seq, media / MEDIA_TICKS_PER_S, float(stamp),
        bool(flags & _RESTART),
    )  # fmt: skip


def token_matches(given: str | None, expected: str) -> bool:
    """Whether ``given`` is the token (constant-time comparison)."""
    return given is not None and hmac.compare_digest(given.encode(), expected.encode())


@dataclass(slots=True)
class ViewerQueue:
    """One viewer's frames waiting to be sent: bounded, the oldest dropped when full, so
    a slow viewer loses frames and never holds up the others."""

    limit: int = QUEUE_FRAMES
    frames: deque[bytes | str] = field(default_factory=deque)
    queued: int = 0
    dropped: int = 0

    def put(self, data: bytes | str) -> None:
        """Queue a frame (bytes) or a control message (str)."""
        if len(self.frames) >= self.limit:
            self.frames.popleft()
            self.dropped += 1
        self.frames.append(data)
        self.queued += 1

    def pop(self) -> bytes | str | None:
        """The oldest thing waiting, or None."""
        return self.frames.popleft() if self.frames else None


class Hub:
    """The viewers, and the frames relayed to them: ``publish`` numbers each frame and
    puts it in every viewer's queue."""

    def __init__(self, queue_frames: int = QUEUE_FRAMES, max_viewers: int = MAX_VIEWERS) -> None:
        self.queue_frames = queue_frames
        self.max_viewers = max_viewers
        self.viewers: dict[int, ViewerQueue] = {}
        self.frames_sent = 0
        self._next_id = 1
        self._restart = False

    def join(self) -> tuple[int, ViewerQueue]:
        """A new viewer's id and queue; WebError when ``max_viewers`` are connected."""
        if len(self.viewers) >= self.max_viewers:
            raise WebError(f"{len(self.viewers)} viewers already, the limit is {self.max_viewers}")
        viewer = self._next_id
        self._next_id += 1
        self.viewers[viewer] = ViewerQueue(self.queue_frames)
        return viewer, self.viewers[viewer]

    def leave(self, viewer: int) -> None:
        self.viewers.pop(viewer, None)

    def restart(self) -> None:
        """The next frame starts a new timeline (the sender restarted, a loop began)."""
        self._restart = True

    def publish(
        self, codes: Sequence[int], tracked: bool, media_s: float, stamp_ms: float
    ) -> WebFrame:
        """Number a frame, pack it once and queue it for every viewer."""
        frame = WebFrame(
            tuple(int(c) for c in codes), bool(tracked), self.frames_sent, media_s, stamp_ms,
            self._restart,
        )  # fmt: skip
        data = pack_frame(frame)
        self._restart = False
        self.frames_sent += 1
        for queue in self.viewers.values():
            queue.put(data)
        return frame

    def announce(self, message: str) -> None:
        """A control message (JSON text, e.g. the stream's new fps) for every viewer."""
        for queue in self.viewers.values():
            queue.put(message)


class StatsBoard:
    """What the pages report (their counts once a second) and what the server counted,
    as ``/stats.json``: ``{"viewers": [{"id", "frames_received", "frames_drawn", "fps",
    "latency_ms_p95", ...}], "frames_sent"}``. A viewer that left stays for ``keep_s``."""

    def __init__(self, keep_s: float = 60.0) -> None:
        self.keep_s = keep_s
        self._reports: dict[int, dict[str, Any]] = {}
        self._left: dict[int, float] = {}

    def report(self, viewer: int, message: Mapping[str, Any]) -> None:
        """A page's report; WebError (naming the key) for anything that is not a count."""
        entry: dict[str, Any] = {}
        for key in REPORT_KEYS:
            value = message.get(key)
            if value is None:
                entry[key] = None
                continue
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise WebError(f"report {key} is {value!r}, expected a number")
            if not math.isfinite(value) or value < 0:
                raise WebError(f"report {key} is {value!r}, expected a finite number >= 0")
            entry[key] = value
        self._reports[viewer] = entry

    def left(self, viewer: int, now: float) -> None:
        self._left[viewer] = now

    def snapshot(self, hub: Hub, now: float) -> dict[str, Any]:
        for viewer, since in list(self._left.items()):
            if now - since > self.keep_s:
                self._reports.pop(viewer, None)
                del self._left[viewer]
        viewers = []
        for viewer in sorted(set(self._reports) | set(hub.viewers)):
            entry: dict[str, Any] = {"id": viewer}
            entry.update(self._reports.get(viewer, dict.fromkeys(REPORT_KEYS)))
            queue = hub.viewers.get(viewer)
            entry["connected"] = queue is not None
            entry["server_dropped"] = queue.dropped if queue is not None else None
            viewers.append(entry)
        return {"viewers": viewers, "frames_sent": hub.frames_sent}


class RecordingPacer:
    """Which frames of a recording are due: frame i at ``start + times[i] / speed``.

    ``due(now)`` gives the frames that came due since the last call (all of them, in
    order, even after a stall: a frame late is sent late, never skipped);
    ``next_deadline()`` is when the next one comes due (None: the recording is done).
    With ``loop``, the recording starts again one frame interval after its last frame.
    """

    def __init__(
        self, times: Sequence[float], start: float, *, interval: float, loop: bool = False
    ) -> None:
        if not times:
            raise WebError("the recording holds no frames")
        self.times = [float(t) for t in times]
        self.start = start
        self.loop = loop
        self.length = self.times[-1] + interval
        self.index = 0
        self.laps = 0

    def next_deadline(self) -> float | None:
        if self.index >= len(self.times):
            if not self.loop:
                return None
            self.index = 0
            self.laps += 1
        return self.start + self.laps * self.length + self.times[self.index]

    def due(self, now: float) -> list[tuple[int, float]]:
        """(index, media time) of each frame due; a lap's media times follow the last's."""
        out: list[tuple[int, float]] = []
        while (deadline := self.next_deadline()) is not None and deadline <= now:
            out.append((self.index, self.laps * self.length + self.times[self.index]))
            self.index += 1
        return out
