"""The .ifp byte stream, sans-IO: its layout, its items and RecordingEncoder (bytes out).

This file knows the .ifp byte layout (docs/protocol.md section 6); it knows nothing about
files, pipes or the Recording value, so a pipe (``inkface play --stdout | inkface receive
--stdin``) and a file use the same code. The decoder, bytes in, is _ifp_decoder.py.
"""

from __future__ import annotations

import math
import struct
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Final

import msgpack
import numpy as np
import numpy.typing as npt

from ._errors import ProtocolError
from ._params import PARAM_COUNT

__all__ = [
    "EXTRA_LIMIT",
    "IFP_MAGIC",
    "IFP_VERSION",
    "MAX_FPS",
    "MAX_GAP_MS",
    "MIN_FPS",
    "UNITS",
    "RecordedFrame",
    "RecordingEncoder",
    "RecordingEnd",
    "RecordingExtra",
    "RecordingHeader",
    "RecordingItem",
    "RecordingTruncated",
    "check_fps",
    "gap_error",
]

IFP_MAGIC: Final = b"\x89IFP\r\n\x1a\n"
IFP_VERSION: Final = 1
TAG_UNTRACKED: Final = 0x00
TAG_TRACKED: Final = 0x01
TAG_EXTRA: Final = 0xFE
TAG_END: Final = 0xFF
PREAMBLE = len(IFP_MAGIC) + 3  # magic, version u8, header length u16
FRAME_RECORD = struct.Struct(">B10sI")  # tag, ten codes, time in ms
EXTRA_RECORD = struct.Struct(">BI")  # tag, length of the msgpack map that follows
END_RECORD = struct.Struct(">BII")  # tag, frame count, CRC-32
MAX_TIME_MS: Final = 0xFFFFFFFF
MIN_FPS: Final = 1.0
"""Lowest nominal frame rate of a recording (frames per second)."""
MAX_FPS: Final = 1000.0
"""Highest nominal frame rate of a recording (frames per second)."""
MAX_GAP_MS: Final = 60_000
"""Longest time between two frames (and from the start to the first frame), in ms."""
EXTRA_LIMIT: Final = 48 * 2**20
"""Longest extra record body (bytes): room for the unused FAPs of any readable .fap file."""


UNITS: Final = "inkface-params-1"
"""The header's ``units``: codes as defined in docs/protocol.md section 2 (parameter table 1)."""


def check_fps(fps: object) -> float:
    """``fps`` as a float; ProtocolError unless it is a number in 1..1000."""
    if (
        isinstance(fps, bool)
        or not isinstance(fps, int | float)
        or not (math.isfinite(fps) and MIN_FPS <= fps <= MAX_FPS)
    ):
        raise ProtocolError(
            f"recording fps is {fps!r}, it must be a number in {MIN_FPS:g}..{MAX_FPS:g}"
        )
    return float(fps)


def gap_error(index: int, ms: int, last_ms: int) -> ProtocolError:
    after = "the previous frame" if index else "the start"
    return ProtocolError(
        f"frame {index} field time_ms is {ms}, {ms - last_ms} ms after {after}; "
        f"the longest gap is {MAX_GAP_MS} ms"
    )


# --- stream items ------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class RecordingHeader:
    fps: float
    metadata: dict[str, object]


@dataclass(frozen=True, slots=True)
class RecordedFrame:
    """Frame ``index`` (0-based): ten codes, tracked flag, ``time`` in seconds from the start."""

    index: int
    codes: tuple[int, ...]
    tracked: bool
    time: float


@dataclass(frozen=True, slots=True)
class RecordingExtra:
    """The extra record: bulk data kept with the recording but not in its header."""

    data: dict[str, object]


@dataclass(frozen=True, slots=True)
class RecordingEnd:
    """The end record: ``frames`` whole frames, CRC checked."""

    frames: int


@dataclass(frozen=True, slots=True)
class RecordingTruncated:
    """The stream stopped before its end record; ``partial_bytes`` of a record were left over."""

    frames: int
    partial_bytes: int


RecordingItem = RecordingHeader | RecordedFrame | RecordingExtra | RecordingEnd | RecordingTruncated


# --- encoder -----------------------------------------------------------------------------


def _check_metadata(metadata: Mapping[str, object], what: str = "metadata") -> bytes:
    if not all(isinstance(key, str) for key in metadata):
        raise ProtocolError(f"recording {what} must be a map with str keys")
    try:
        packed: bytes = msgpack.packb(dict(metadata), use_bin_type=True)
    except (TypeError, ValueError, OverflowError) as error:
        raise ProtocolError(f"recording {what} is not msgpack-able: {error}") from None
    return packed


def _extra_body(extra: Mapping[str, object] | None) -> bytes:
    """The extra record's body (b"" for none: no record is written)."""
    if not extra:
        return b""
    body = _check_metadata(extra, "extra data")
    if len(body) > EXTRA_LIMIT:
        raise ProtocolError(
            f"recording extra data is {len(body)} bytes, the limit is {EXTRA_LIMIT}"
        )
    return body


class RecordingEncoder:
    """Bytes of an .ifp stream, piece by piece: ``header()``, ``frame(...)`` each, ``end()``.

    ``extra``: bulk data (a map with str keys, e.g. per-frame side data) that ``end()``
    writes in the extra record before the end record; none by default.
    """

    def __init__(
        self,
        fps: float,
        metadata: Mapping[str, object] | None = None,
        extra: Mapping[str, object] | None = None,
    ) -> None:
        self.fps = check_fps(fps)
        self._metadata = dict(metadata or {})
        _check_metadata(self._metadata)
        self._extra = _extra_body(extra)
        self._crc = 0
        self._frames = 0
        self._last_ms = 0
        self._state = "header"

    def _emit(self, data: bytes) -> bytes:
        self._crc = zlib.crc32(data, self._crc)
        return data

    def header(self) -> bytes:
        if self._state != "header":
            raise ProtocolError("recording header already written")
        self._state = "frames"
        body = msgpack.packb(
            {"fps": self.fps, "units": UNITS, "metadata": self._metadata},
            use_bin_type=True,
        )
        if len(body) > 0xFFFF:
            raise ProtocolError(f"recording header is {len(body)} bytes, the limit is 65535")
        return self._emit(IFP_MAGIC + struct.pack(">BH", IFP_VERSION, len(body)) + body)

    def frame(self, codes: npt.ArrayLike, tracked: bool, time: float | None = None) -> bytes:
        """One frame record; ``time`` in seconds from the start (default: index / fps)."""
        if self._state != "frames":
            raise ProtocolError(f"recording frame written in state {self._state!r}")
        array = np.asarray(codes)
        if array.shape != (PARAM_COUNT,) or (array.size and (array.min() < 0 or array.max() > 255)):
            raise ProtocolError(
                f"frame codes have shape {array.shape}, expected ({PARAM_COUNT},) in 0..255"
            )
        seconds = self._frames / self.fps if time is None else float(time)
        ms = round(seconds * 1000.0) if math.isfinite(seconds) else -1
        if not self._last_ms <= ms <= MAX_TIME_MS:
            raise ProtocolError(
                f"frame {self._frames} time is {seconds!r} s, it must be "
                f"{self._last_ms / 1000:g}..{MAX_TIME_MS / 1000:g} s (non-decreasing)"
            )
        if ms - self._last_ms > MAX_GAP_MS:
            raise gap_error(self._frames, ms, self._last_ms)
        self._last_ms = ms
        self._frames += 1
        tag = TAG_TRACKED if tracked else TAG_UNTRACKED
        return self._emit(FRAME_RECORD.pack(tag, bytes(array.astype(np.uint8)), ms))

    def end(self) -> bytes:
        if self._state != "frames":
            raise ProtocolError(f"recording end written in state {self._state!r}")
        self._state = "done"
        extra = b""
        if self._extra:
            extra = self._emit(EXTRA_RECORD.pack(TAG_EXTRA, len(self._extra)) + self._extra)
        return extra + END_RECORD.pack(TAG_END, self._frames, self._crc)
