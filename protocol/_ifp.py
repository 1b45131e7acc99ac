"""The .ifp byte stream, sans-IO: RecordingEncoder (bytes out) and RecordingDecoder (bytes in).

This file knows the .ifp byte layout (docs/protocol.md section 6); it knows nothing about
files, pipes or the Recording value, so a pipe (``inkface play --stdout | inkface receive
--stdin``) and a file use the same code.
"""

from __future__ import annotations

import math
import struct
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Final

import msgpack
import numpy as np
import numpy.typing as npt

from ._errors import ProtocolError
from ._params import PARAM_COUNT

__all__ = [
    "IFP_MAGIC",
    "IFP_VERSION",
    "UNITS",
    "RecordedFrame",
    "RecordingDecoder",
    "RecordingEncoder",
    "RecordingEnd",
    "RecordingHeader",
    "RecordingItem",
    "RecordingTruncated",
    "check_fps",
]

IFP_MAGIC: Final = b"\x89IFP\r\n\x1a\n"
IFP_VERSION: Final = 1
TAG_UNTRACKED: Final = 0x00
TAG_TRACKED: Final = 0x01
TAG_END: Final = 0xFF
_PREAMBLE = len(IFP_MAGIC) + 3  # magic, version u8, header length u16
_FRAME = struct.Struct(">B10sI")  # tag, ten codes, time in ms
_END = struct.Struct(">BII")  # tag, frame count, CRC-32
_MAX_TIME_MS: Final = 0xFFFFFFFF
_MAX_FPS: Final = 1000.0


UNITS: Final = "inkface-params-1"
"""The header's ``units``: codes as defined in docs/protocol.md section 2 (parameter table 1)."""


def check_fps(fps: object) -> float:
    """``fps`` as a float; ProtocolError unless it is a number in (0, 1000]."""
    if (
        isinstance(fps, bool)
        or not isinstance(fps, int | float)
        or not (math.isfinite(fps) and 0 < fps <= _MAX_FPS)
    ):
        raise ProtocolError(f"recording fps is {fps!r}, it must be a number in (0, {_MAX_FPS:g}]")
    return float(fps)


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
class RecordingEnd:
    """The end record: ``frames`` whole frames, CRC checked."""

    frames: int


@dataclass(frozen=True, slots=True)
class RecordingTruncated:
    """The stream stopped before its end record; ``partial_bytes`` of a record were left over."""

    frames: int
    partial_bytes: int


RecordingItem = RecordingHeader | RecordedFrame | RecordingEnd | RecordingTruncated


# --- encoder -----------------------------------------------------------------------------


def _check_metadata(metadata: Mapping[str, object]) -> bytes:
    try:
        packed: bytes = msgpack.packb(dict(metadata), use_bin_type=True)
    except (TypeError, ValueError, OverflowError) as error:
        raise ProtocolError(f"recording metadata is not msgpack-able: {error}") from None
    return packed


class RecordingEncoder:
    """Bytes of an .ifp stream, piece by piece: ``header()``, ``frame(...)`` each, ``end()``."""

    def __init__(self, fps: float, metadata: Mapping[str, object] | None = None) -> None:
        self.fps = check_fps(fps)
        self._metadata = dict(metadata or {})
        _check_metadata(self._metadata)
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
        if not self._last_ms <= ms <= _MAX_TIME_MS:
            raise ProtocolError(
                f"frame {self._frames} time is {seconds!r} s, it must be "
                f"{self._last_ms / 1000:g}..{_MAX_TIME_MS / 1000:g} s (non-decreasing)"
            )
        self._last_ms = ms
        self._frames += 1
        tag = TAG_TRACKED if tracked else TAG_UNTRACKED
        return self._emit(_FRAME.pack(tag, bytes(array.astype(np.uint8)), ms))

    def end(self) -> bytes:
        if self._state != "frames":
            raise ProtocolError(f"recording end written in state {self._state!r}")
        self._state = "done"
        return _END.pack(TAG_END, self._frames, self._crc)


# --- decoder -----------------------------------------------------------------------------


def _describe(data: bytes) -> str:
    return " ".join(f"{b:02x}" for b in data[: len(IFP_MAGIC)])


def _parse_header(body: bytes) -> RecordingHeader:
    try:
        header: Any = msgpack.unpackb(body, raw=False, strict_map_key=True)
    except (ValueError, TypeError, msgpack.UnpackException) as error:
        raise ProtocolError(f"recording header is not valid msgpack: {error}") from None
    if not isinstance(header, dict):
        raise ProtocolError(
            f"recording header is a msgpack {type(header).__name__}, it must be a map"
        )
    keys = set(header)
    expected = {"fps", "units", "metadata"}
    if keys != expected:
        raise ProtocolError(
            f"recording header keys are {sorted(map(str, keys))}, they must be {sorted(expected)}"
        )
    try:
        fps = check_fps(header["fps"])
    except ProtocolError as error:
        raise ProtocolError(f"{error} (header field fps)") from None
    if header["units"] != UNITS:
        raise ProtocolError(
            f"recording header field units is {header['units']!r:.80}, "
            f"this reader reads only {UNITS!r}"
        )
    metadata = header["metadata"]
    if not isinstance(metadata, dict) or not all(isinstance(key, str) for key in metadata):
        raise ProtocolError(
            f"recording header field metadata is {type(metadata).__name__} {metadata!r:.60}, "
            "it must be a map with str keys"
        )
    return RecordingHeader(fps=fps, metadata=metadata)


class RecordingDecoder:
    """Incremental .ifp decoder: ``feed(chunk)`` -> items; ``close()`` at end of input.

    ProtocolError for anything that is not a well-formed .ifp stream (naming field, value
    and limit). A stream that stops early is not an error: ``close()`` returns a
    RecordingTruncated item after every whole frame.
    """

    def __init__(self) -> None:
        self._buffer = bytearray()
        self._pos = 0  # read position in _buffer
        self._offset = 0  # stream offset of _buffer[_pos]
        self._crc = 0
        self._frames = 0
        self._last_ms = 0
        self.header: RecordingHeader | None = None
        self.finished = False

    def feed(self, data: bytes) -> list[RecordingItem]:
        """Decode what ``data`` completes; the items, in stream order."""
        self._buffer += data
        items: list[RecordingItem] = []
        try:
            while (item := self._next()) is not None:
                items.append(item)
        finally:
            del self._buffer[: self._pos]
            self._pos = 0
        return items

    def close(self) -> list[RecordingItem]:
        """End of input. [RecordingTruncated] if the end record never came, else []."""
        if self.header is None:
            got = bytes(self._buffer)
            if len(got) < len(IFP_MAGIC):
                raise ProtocolError(
                    f"not an .ifp recording: {len(got)} bytes, "
                    f"the shortest .ifp is {_PREAMBLE + _END.size + 1}"
                )
            raise ProtocolError(f"recording ends inside its header after {len(got)} bytes")
        if self.finished:
            return []
        return [RecordingTruncated(frames=self._frames, partial_bytes=self._left)]

    @property
    def _left(self) -> int:
        return len(self._buffer) - self._pos

    def _take(self, size: int) -> bytes:
        chunk = bytes(self._buffer[self._pos : self._pos + size])
        self._pos += size
        self._offset += size
        return chunk

    def _next(self) -> RecordingItem | None:
        if self.finished:
            if self._left:
                raise ProtocolError(
                    f"recording has {self._left} byte(s) after its end record "
                    f"at offset {self._offset}"
                )
            return None
        if self.header is None:
            return self._read_header()
        if not self._left:
            return None
        tag = self._buffer[self._pos]
        if tag == TAG_END:
            return self._read_end()
        if tag not in (TAG_TRACKED, TAG_UNTRACKED):
            raise ProtocolError(
                f"record tag at offset {self._offset} is 0x{tag:02x}, "
                "it must be 0x00 (untracked), 0x01 (tracked) or 0xff (end)"
            )
        if self._left < _FRAME.size:
            return None
        raw = self._take(_FRAME.size)
        _, codes, ms = _FRAME.unpack(raw)
        if ms < self._last_ms:
            raise ProtocolError(
                f"frame {self._frames} field time_ms is {ms}, it must be >= {self._last_ms} "
                "(the previous frame's time)"
            )
        self._crc = zlib.crc32(raw, self._crc)
        self._last_ms = ms
        frame = RecordedFrame(
            index=self._frames, codes=tuple(codes), tracked=tag == TAG_TRACKED, time=ms / 1000.0
        )
        self._frames += 1
        return frame

    def _read_header(self) -> RecordingItem | None:
        got = bytes(self._buffer[: len(IFP_MAGIC)])
        if not IFP_MAGIC.startswith(got):
            raise ProtocolError(
                f"not an .ifp recording: it starts with {_describe(got)}, "
                f"an .ifp starts with {_describe(IFP_MAGIC)}"
            )
        if len(self._buffer) < _PREAMBLE:
            return None
        version, length = struct.unpack(">BH", self._buffer[len(IFP_MAGIC) : _PREAMBLE])
        if version != IFP_VERSION:
            raise ProtocolError(
                f"recording field version is {version}, this reader reads only {IFP_VERSION}"
            )
        if length == 0:
            raise ProtocolError("recording field header_length is 0, it must be 1..65535")
        if len(self._buffer) < _PREAMBLE + length:
            return None
        raw = self._take(_PREAMBLE + length)
        self.header = _parse_header(raw[_PREAMBLE:])
        self._crc = zlib.crc32(raw)
        return self.header

    def _read_end(self) -> RecordingItem | None:
        if self._left < _END.size:
            return None
        offset = self._offset
        _, count, crc = _END.unpack(self._take(_END.size))
        if count != self._frames:
            raise ProtocolError(
                f"end record at offset {offset} field frame_count is {count}, "
                f"the recording holds {self._frames} frames"
            )
        if crc != self._crc:
            raise ProtocolError(
                f"end record at offset {offset} field crc32 is {crc:08x}, "
                f"the bytes before it give {self._crc:08x}"
            )
        self.finished = True
        return RecordingEnd(frames=count)
