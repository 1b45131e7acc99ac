"""The .ifp byte stream, sans-IO, inwards: RecordingDecoder (bytes in, items out).

This file knows how to check and split an .ifp stream (docs/protocol.md section 6; the
layout's constants and the items are _ifp.py's); it knows nothing about files, pipes or
the Recording value.
"""

from __future__ import annotations

import struct
import zlib
from typing import Any

import msgpack

from ._errors import ProtocolError
from ._ifp import (
    END_RECORD,
    EXTRA_LIMIT,
    EXTRA_RECORD,
    FRAME_RECORD,
    IFP_MAGIC,
    IFP_VERSION,
    MAX_GAP_MS,
    PREAMBLE,
    TAG_END,
    TAG_EXTRA,
    TAG_TRACKED,
    TAG_UNTRACKED,
    UNITS,
    RecordedFrame,
    RecordingEnd,
    RecordingExtra,
    RecordingHeader,
    RecordingItem,
    RecordingTruncated,
    check_fps,
    gap_error,
)

__all__ = ["RecordingDecoder"]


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


def _parse_extra(body: bytes, offset: int) -> dict[str, object]:
    where = f"extra record at offset {offset}"
    try:
        data: Any = msgpack.unpackb(body, raw=False, strict_map_key=True)
    except (ValueError, TypeError, msgpack.UnpackException) as error:
        raise ProtocolError(f"{where} is not valid msgpack: {error}") from None
    if not isinstance(data, dict) or not data or not all(isinstance(k, str) for k in data):
        raise ProtocolError(
            f"{where} is {type(data).__name__} {data!r:.60}, it must be a non-empty map "
            "with str keys"
        )
    return data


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
        self._extra_at: int | None = None  # stream offset of the extra record, once read
        self.header: RecordingHeader | None = None
        self.extra: RecordingExtra | None = None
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
                    f"the shortest .ifp is {PREAMBLE + END_RECORD.size + 1}"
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
        if tag not in (TAG_TRACKED, TAG_UNTRACKED, TAG_EXTRA):
            raise ProtocolError(
                f"record tag at offset {self._offset} is 0x{tag:02x}, it must be "
                "0x00 (untracked), 0x01 (tracked), 0xfe (extra) or 0xff (end)"
            )
        if self._extra_at is not None:
            raise ProtocolError(
                f"record at offset {self._offset} follows the extra record at offset "
                f"{self._extra_at}: only the end record may"
            )
        if tag == TAG_EXTRA:
            return self._read_extra()
        if self._left < FRAME_RECORD.size:
            return None
        raw = self._take(FRAME_RECORD.size)
        _, codes, ms = FRAME_RECORD.unpack(raw)
        if ms < self._last_ms:
            raise ProtocolError(
                f"frame {self._frames} field time_ms is {ms}, it must be >= {self._last_ms} "
                "(the previous frame's time)"
            )
        if ms - self._last_ms > MAX_GAP_MS:
            raise gap_error(self._frames, ms, self._last_ms)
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
        if len(self._buffer) < PREAMBLE:
            return None
        version, length = struct.unpack(">BH", self._buffer[len(IFP_MAGIC) : PREAMBLE])
        if version != IFP_VERSION:
            raise ProtocolError(
                f"recording field version is {version}, this reader reads only {IFP_VERSION}"
            )
        if length == 0:
            raise ProtocolError("recording field header_length is 0, it must be 1..65535")
        if len(self._buffer) < PREAMBLE + length:
            return None
        raw = self._take(PREAMBLE + length)
        self.header = _parse_header(raw[PREAMBLE:])
        self._crc = zlib.crc32(raw)
        return self.header

    def _read_extra(self) -> RecordingItem | None:
        if self._left < EXTRA_RECORD.size:
            return None
        _, length = EXTRA_RECORD.unpack_from(self._buffer, self._pos)
        if not 1 <= length <= EXTRA_LIMIT:
            raise ProtocolError(
                f"extra record at offset {self._offset} field length is {length}, "
                f"it must be 1..{EXTRA_LIMIT}"
            )
        if self._left < EXTRA_RECORD.size + length:
            return None
        offset = self._offset
        raw = self._take(EXTRA_RECORD.size + length)
        data = _parse_extra(raw[EXTRA_RECORD.size :], offset)
        self._crc = zlib.crc32(raw, self._crc)
        self._extra_at = offset
        self.extra = RecordingExtra(data)
        return self.extra

    def _read_end(self) -> RecordingItem | None:
        if self._left < END_RECORD.size:
            return None
        offset = self._offset
        _, count, crc = END_RECORD.unpack(self._take(END_RECORD.size))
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
