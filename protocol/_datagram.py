"""Datagram format v1: header, stream block, key/delta/held frame records, refresh slot,
auth trailer slot.

This file knows bit layouts and the Rice code; it knows nothing about time, sockets or
what a receiver does with a lost datagram (that is _session.py). docs/protocol.md section 3
is the normative description; the constants below are its numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from ._bits import BitReader, BitWriter
from ._errors import ProtocolError
from ._params import PARAM_COUNT

__all__ = [
    "AUTH_TAG_BYTES",
    "ALL_FRESH",
    "CLOCK_MODULUS",
    "HEADER_BYTES",
    "KIND_FAP",
    "KIND_PARAMETERS",
    "MAX_FRAMES_PER_DATAGRAM",
    "SEQ_MODULUS",
    "STREAM_BLOCK_BYTES",
    "TIMESTAMP_MODULUS",
    "REFRESH_CYCLE",
    "VERSION",
    "Datagram",
    "DatagramHeader",
    "DeltaFrame",
    "FrameRecord",
    "HeldFrame",
    "KeyFrame",
    "RawDatagram",
    "RepeatFrame",
    "StreamInfo",
    "apply_frames",
    "decode_datagram",
    "delta_frame",
    "encode_datagram",
    "frame_records",
    "join_datagram",
    "refresh_index",
    "split_datagram",
]

VERSION: Final = 1
KIND_PARAMETERS: Final = 0
KIND_FAP: Final = 1
_KIND_NAMES: Final = {KIND_PARAMETERS: "parameter frames", KIND_FAP: "FAP frames"}
MAX_FRAMES_PER_DATAGRAM: Final = 8
SEQ_MODULUS: Final = 1 << 7
CLOCK_MODULUS: Final = 1 << 24
TIMESTAMP_MODULUS: Final = 1 << 16
HEADER_BYTES: Final = 2
STREAM_BLOCK_BYTES: Final = 8
AUTH_TAG_BYTES: Final = 4
RICE_MAX_SHIFT: Final = 3
RICE_ESCAPE: Final = 8  # a unary prefix of this many 1 bits is followed by the raw 8-bit value
REFRESH_CYCLE: Final = 16
"""Delta datagrams seq = 0..9 (mod 16) carry parameter seq mod 16 in their refresh slot;
seq = 10..15 (mod 16) carry none. 16 divides the 128 sequence numbers."""
RICE_BASE: Final = (0, 0, 0, 1, 1, 0, 0, 1, 1, 1)
"""Per parameter, added to a delta frame's shift: the Rice parameter of parameter i is
RICE_BASE[i] + shift. Lids and lips change several codes a frame, the pupil midpoint
and the angle about one (docs/protocol.md 3.3)."""
ALL_FRESH: Final = (1 << PARAM_COUNT) - 1

Codes = tuple[int, ...]


@dataclass(frozen=True, slots=True)
class DatagramHeader:
    """The two header bytes every v1 datagram starts with (any payload kind)."""

    kind: int
    auth: bool
    key: bool
    count: int
    seq: int
    version: int = VERSION


@dataclass(frozen=True, slots=True)
class StreamInfo:
    """The 8-byte stream block of a key datagram.

    ``clock`` is the frame clock (mod 2**24) of the datagram's first frame,
    ``timestamp_ms`` the sender's clock in milliseconds (mod 2**16) when it was captured.
    """

    stream_id: int
    fps_centi: int
    clock: int
    timestamp_ms: int

    @property
    def fps(self) -> float:
        return self.fps_centi / 100.0


@dataclass(frozen=True, slots=True)
class KeyFrame:
    """First frame of a key datagram: all ten codes, absolute."""

    tracked: bool
    codes: Codes


@dataclass(frozen=True, slots=True)
class DeltaFrame:
    """A tracked frame as ten signed differences (-128..127, mod 256) from the previous frame.

    ``refresh``: in the first delta frame of a datagram without a stream block, the
    absolute code (0..255) of parameter ``refresh_index(seq)`` (its delta is then 0 here and
    not sent); None in every other delta frame (docs/protocol.md 3.3, "refresh slot").
    """

    shift: int
    deltas: Codes
    refresh: int | None = None


@dataclass(frozen=True, slots=True)
class HeldFrame:
    """A frame without a face: the codes stay those of the previous frame."""


@dataclass(frozen=True, slots=True)
class RepeatFrame:
    """A tracked frame whose codes are those of the previous frame (2 bits)."""


FrameRecord = KeyFrame | DeltaFrame | HeldFrame | RepeatFrame


@dataclass(frozen=True, slots=True)
class Datagram:
    """A parameter-frame datagram (kind 0), field for field.

    ``stream`` is present exactly when ``frames[0]`` is a KeyFrame (a key datagram).
    ``auth_tag`` is the 4-byte trailer of an authenticated datagram (docs/protocol.md,
    "Authentication"); this codec carries it but does not check it.
    """

    seq: int
    frames: tuple[FrameRecord, ...]
    stream: StreamInfo | None = None
    auth_tag: bytes | None = None

    @property
    def is_key(self) -> bool:
        return self.stream is not None


@dataclass(frozen=True, slots=True)
class RawDatagram:
    """Any v1 datagram split into header, stream block, opaque body and auth tag.

    Used for payload kinds whose body this module does not parse (FAP frames).
    """

    header: DatagramHeader
    stream: StreamInfo | None
    body: bytes
    auth_tag: bytes | None


# --- header and stream block -------------------------------------------------------------


def _check(field: str, value: int, low: int, high: int) -> None:
    if not low <= value <= high:
        raise ProtocolError(f"field {field} is {value}, it must be {low}..{high}")


def refresh_index(seq: int) -> int | None:
    """The parameter whose absolute code rides in delta datagram ``seq``'s refresh slot,
    or None for a datagram without one."""
    slot = seq % REFRESH_CYCLE
    return slot if slot < PARAM_COUNT else None


def _pack_header(header: DatagramHeader) -> bytes:
    _check("version", header.version, VERSION, VERSION)
    _check("kind", header.kind, 0, 1)
    _check("count", header.count, 1, MAX_FRAMES_PER_DATAGRAM)
    _check("seq", header.seq, 0, SEQ_MODULUS - 1)
    word = (
        header.version << 14
        | header.kind << 12
        | int(header.auth) << 11
        | int(header.key) << 10
        | (header.count - 1) << 7
        | header.seq
    )
    return word.to_bytes(2, "big")


def _unpack_header(data: bytes) -> DatagramHeader:
    if len(data) < HEADER_BYTES:
        raise ProtocolError(
            f"datagram is {len(data)} bytes, the shortest is 3 (2-byte header + body)"
        )
    word = int.from_bytes(data[:2], "big")
    version = word >> 14
    if version != VERSION:
        raise ProtocolError(
            f"field version is {version}, this receiver speaks only version {VERSION}"
        )
    kind = (word >> 12) & 3
    if kind not in _KIND_NAMES:
        raise ProtocolError(
            f"field kind is {kind}, it must be 0 (parameters) or 1 (FAP); 2..3 are reserved"
        )
    return DatagramHeader(
        kind=kind,
        auth=bool(word >> 11 & 1),
        key=bool(word >> 10 & 1),
        count=((word >> 7) & 7) + 1,
        seq=word & 0x7F,
    )


def _pack_stream(stream: StreamInfo) -> bytes:
    _check("stream_id", stream.stream_id, 0, 255)
    _check("fps_centi", stream.fps_centi, 1, 0xFFFF)
    _check("clock", stream.clock, 0, CLOCK_MODULUS - 1)
    _check("timestamp_ms", stream.timestamp_ms, 0, TIMESTAMP_MODULUS - 1)
    return (
        bytes([stream.stream_id])
        + stream.fps_centi.to_bytes(2, "big")
        + stream.clock.to_bytes(3, "big")
        + stream.timestamp_ms.to_bytes(2, "big")
    )


def _unpack_stream(block: bytes) -> StreamInfo:
    fps_centi = int.from_bytes(block[1:3], "big")
    if fps_centi == 0:
        raise ProtocolError(
            "field fps_centi is 0, it must be 1..65535 (hundredths of a frame per second)"
        )
    return StreamInfo(
        stream_id=block[0],
        fps_centi=fps_centi,
        clock=int.from_bytes(block[3:6], "big"),
        timestamp_ms=int.from_bytes(block[6:8], "big"),
    )


def split_datagram(data: bytes) -> RawDatagram:
    """Header, stream block, body and auth tag of any v1 datagram; ProtocolError if malformed.

    The body is not parsed (and may be empty here); kind-specific decoders check it.
    """
    data = bytes(data)
    header = _unpack_header(data)
    offset = HEADER_BYTES
    stream = None
    tail = AUTH_TAG_BYTES if header.auth else 0
    need = offset + (STREAM_BLOCK_BYTES if header.key else 0) + tail + 1
    if len(data) < need:
        raise ProtocolError(
            f"datagram is {len(data)} bytes, a {'key ' if header.key else ''}datagram"
            f"{' with an auth tag' if header.auth else ''} needs at least {need}"
        )
    if header.key:
        stream = _unpack_stream(data[offset : offset + STREAM_BLOCK_BYTES])
        offset += STREAM_BLOCK_BYTES
    body = data[offset : len(data) - tail]
    auth_tag = data[len(data) - tail :] if header.auth else None
    return RawDatagram(header=header, stream=stream, body=body, auth_tag=auth_tag)


def join_datagram(raw: RawDatagram) -> bytes:
    """Inverse of split_datagram (checks every field)."""
    header = raw.header
    if header.key != (raw.stream is not None):
        raise ProtocolError(
            f"key flag is {int(header.key)} but the stream block is "
            f"{'absent' if raw.stream is None else 'present'}"
        )
    if header.auth != (raw.auth_tag is not None):
        raise ProtocolError(
            f"auth flag is {int(header.auth)} but the auth tag is "
            f"{'absent' if raw.auth_tag is None else 'present'}"
        )
    if raw.auth_tag is not None and len(raw.auth_tag) != AUTH_TAG_BYTES:
        raise ProtocolError(
            f"field auth_tag is {len(raw.auth_tag)} bytes, it must be {AUTH_TAG_BYTES}"
        )
    if not raw.body:
        raise ProtocolError("datagram body is 0 bytes, it must be at least 1")
    parts = [_pack_header(header)]
    if raw.stream is not None:
        parts.append(_pack_stream(raw.stream))
    parts.append(raw.body)
    if raw.auth_tag is not None:
        parts.append(raw.auth_tag)
    return b"".join(parts)


# --- frame records (kind 0) --------------------------------------------------------------


def _zigzag(delta: int) -> int:
    return 2 * delta if delta >= 0 else -2 * delta - 1


def _unzigzag(value: int) -> int:
    return value >> 1 if not value & 1 else -((value + 1) >> 1)


def _rice_bits(value: int, shift: int) -> int:
    quotient = value >> shift
    return quotient + 1 + shift if quotient < RICE_ESCAPE else RICE_ESCAPE + 8


def _write_rice(writer: BitWriter, value: int, shift: int) -> None:
    quotient = value >> shift
    if quotient < RICE_ESCAPE:
        writer.write((1 << (quotient + 1)) - 2, quotient + 1)  # quotient ones, then a zero
        if shift:
            writer.write(value & ((1 << shift) - 1), shift)
    else:
        writer.write((1 << RICE_ESCAPE) - 1, RICE_ESCAPE)
        writer.write(value, 8)


def _read_rice(reader: BitReader, shift: int, index: int, i: int) -> int:
    quotient = reader.read_ones(RICE_ESCAPE, "frame {} delta {}", index, i)
    if quotient == RICE_ESCAPE:
        value = reader.read(8, "frame {} delta {}", index, i)
        if value >> shift < RICE_ESCAPE:
            raise ProtocolError(
                f"field frame {index} delta {i} escapes the value {value}, which must be coded "
                f"without escape (escape only for values >= {RICE_ESCAPE << shift} at k={shift})"
            )
        return value
    return (quotient << shift) | (reader.read(shift, "frame {} delta {}", index, i) if shift else 0)


def _check_codes(field: str, values: Codes, low: int, high: int) -> None:
    if len(values) != PARAM_COUNT:
        raise ProtocolError(f"field {field} has {len(values)} values, it must have {PARAM_COUNT}")
    for i, value in enumerate(values):
        if not isinstance(value, int) or not low <= value <= high:
            raise ProtocolError(f"field {field}[{i}] is {value!r}, it must be {low}..{high}")


def _write_frame(writer: BitWriter, frame: FrameRecord, index: int, slot: int | None) -> None:
    """One record; ``slot``: the parameter of the refresh slot when this is the first delta
    frame of a delta datagram, else None."""
    if isinstance(frame, KeyFrame):
        _check_codes("codes", frame.codes, 0, 255)
        writer.write(int(frame.tracked), 1)
        for code in frame.codes:
            writer.write(code, 8)
    elif isinstance(frame, DeltaFrame):
        _check("shift", frame.shift, 0, RICE_MAX_SHIFT)
        _check_codes("deltas", frame.deltas, -128, 127)
        _check_refresh(frame, index, slot)
        writer.write(0b11 << 2 | frame.shift, 4)
        for i, delta in enumerate(frame.deltas):
            if i == slot and frame.refresh is not None:
                writer.write(frame.refresh, 8)
            else:
                _write_rice(writer, _zigzag(delta), frame.shift + RICE_BASE[i])
    elif isinstance(frame, RepeatFrame):
        writer.write(0b10, 2)
    elif isinstance(frame, HeldFrame):
        writer.write(0, 1)
    else:
        raise ProtocolError(f"frame {index} is a {type(frame).__name__}, not a frame record")


def _check_refresh(frame: DeltaFrame, index: int, slot: int | None) -> None:
    if slot is None:
        if frame.refresh is not None:
            raise ProtocolError(
                f"field frame {index} refresh is {frame.refresh}, only the first delta frame "
                "of a datagram without a stream block has a refresh slot"
            )
        return
    if frame.refresh is None:
        raise ProtocolError(
            f"field frame {index} refresh is None, the first delta frame of a delta "
            f"datagram carries parameter {slot}'s absolute code"
        )
    _check(f"frame {index} refresh", frame.refresh, 0, 255)
    if frame.deltas[slot] != 0:
        raise ProtocolError(
            f"field frame {index} delta {slot} is {frame.deltas[slot]}, it must be 0: "
            "that parameter is sent absolute in the refresh slot"
        )


def _check_records(frames: tuple[FrameRecord, ...], key: bool) -> None:
    for index, frame in enumerate(frames):
        if isinstance(frame, KeyFrame) != (index == 0 and key):
            raise ProtocolError(
                f"frame {index} is a {type(frame).__name__}; a KeyFrame comes first in a key "
                "datagram and nowhere else"
            )


def _read_frame(reader: BitReader, index: int, key: bool, slot: int | None) -> FrameRecord:
    if index == 0 and key:
        tracked = bool(reader.read(1, "frame 0 tracked"))
        codes = tuple(reader.read(8, "frame 0 code {}", i) for i in range(PARAM_COUNT))
        return KeyFrame(tracked=tracked, codes=codes)
    if not reader.read(1, "frame {} tracked", index):
        return HeldFrame()
    if not reader.read(1, "frame {} changed", index):
        return RepeatFrame()
    shift = reader.read(2, "frame {} shift", index)
    refresh = None
    deltas = []
    for i in range(PARAM_COUNT):
        if i == slot:
            refresh = reader.read(8, "frame {} refresh", index)
            deltas.append(0)
        else:
            deltas.append(_unzigzag(_read_rice(reader, shift + RICE_BASE[i], index, i)))
    return DeltaFrame(shift=shift, deltas=tuple(deltas), refresh=refresh)


def encode_datagram(datagram: Datagram) -> bytes:
    """Bytes of a parameter datagram; ProtocolError for any field out of range."""
    count = len(datagram.frames)
    _check("count", count, 1, MAX_FRAMES_PER_DATAGRAM)
    _check_records(datagram.frames, datagram.is_key)
    writer = BitWriter()
    slot = None if datagram.is_key else refresh_index(datagram.seq)
    for index, frame in enumerate(datagram.frames):
        _write_frame(writer, frame, index, slot if isinstance(frame, DeltaFrame) else None)
        if isinstance(frame, DeltaFrame):
            slot = None  # only the first delta frame carries the refresh slot
    header = DatagramHeader(
        kind=KIND_PARAMETERS,
        auth=datagram.auth_tag is not None,
        key=datagram.is_key,
        count=count,
        seq=datagram.seq,
    )
    raw = RawDatagram(
        header=header, stream=datagram.stream, body=writer.getvalue(), auth_tag=datagram.auth_tag
    )
    return join_datagram(raw)


def decode_datagram(data: bytes) -> Datagram:
    """Parse a parameter datagram (kind 0) strictly; ProtocolError naming field, value and limit.

    Every accepted ``data`` satisfies ``encode_datagram(decode_datagram(data)) == data``.
    """
    raw = split_datagram(data)
    if raw.header.kind != KIND_PARAMETERS:
        raise ProtocolError(
            f"field kind is {raw.header.kind} ({_KIND_NAMES[raw.header.kind]}), "
            f"this decoder reads kind {KIND_PARAMETERS} (parameter frames)"
        )
    reader = BitReader(raw.body)
    frames: list[FrameRecord] = []
    slot = None if raw.header.key else refresh_index(raw.header.seq)
    for index in range(raw.header.count):
        frame = _read_frame(reader, index, raw.header.key, slot)
        if isinstance(frame, DeltaFrame):
            slot = None
        frames.append(frame)
    reader.check_padding()
    return Datagram(
        seq=raw.header.seq, frames=tuple(frames), stream=raw.stream, auth_tag=raw.auth_tag
    )


# --- frames <-> codes --------------------------------------------------------------------


def delta_frame(previous: Codes, codes: Codes, refresh: int | None = None) -> DeltaFrame:
    """The cheapest DeltaFrame that turns ``previous`` into ``codes`` (ties: smallest shift).

    ``refresh``: the parameter of the refresh slot (``refresh_index(seq)``) when this is the
    first delta frame of a delta datagram; its code is then sent absolute.
    """
    deltas = [((c - p + 128) & 0xFF) - 128 for p, c in zip(previous, codes, strict=True)]
    absolute = None
    if refresh is not None:
        absolute, deltas[refresh] = codes[refresh], 0
    values = [(_zigzag(d), RICE_BASE[i]) for i, d in enumerate(deltas) if i != refresh]
    costs = [
        sum(_rice_bits(v, shift + base) for v, base in values)
        for shift in range(RICE_MAX_SHIFT + 1)
    ]
    return DeltaFrame(shift=costs.index(min(costs)), deltas=tuple(deltas), refresh=absolute)


def frame_records(
    previous: Codes,
    frames: list[tuple[Codes, bool]],
    key: bool,
    seq: int,
    refresh: bool = True,
) -> tuple[FrameRecord, ...]:
    """The records of a datagram ``seq`` holding ``frames`` (codes, tracked) after ``previous``.

    An untracked frame's codes must be those of the frame before it (a held frame). A
    tracked frame without a change is a repeat frame, except the first tracked frame of
    a delta datagram, which carries the refresh slot unless ``refresh`` is False.
    """
    records: list[FrameRecord] = []
    slot = None if key else refresh_index(seq)
    for index, (codes, tracked) in enumerate(frames):
        if index == 0 and key:
            records.append(KeyFrame(tracked=tracked, codes=codes))
        elif tracked and codes == previous and (slot is None or not refresh):
            records.append(RepeatFrame())
        elif tracked:
            records.append(delta_frame(previous, codes, slot))
            slot = None
        else:
            records.append(HeldFrame())
        previous = codes
    return tuple(records)


def apply_frames(datagram: Datagram, previous: Codes | None) -> list[tuple[Codes, bool, int]]:
    """(codes, tracked, fresh) for each frame, given the codes of the frame before the datagram.

    ``fresh`` is a bit mask (bit i: parameter i) of the codes this frame sets absolutely:
    all ten for a key frame, the refreshed one for a refresh slot, none otherwise. A
    receiver that lost a datagram knows parameter i exactly again from the first frame
    whose ``fresh`` has bit i. ``previous`` may be None only for a key datagram;
    ProtocolError if a delta datagram arrives without a reference.
    """
    out: list[tuple[Codes, bool, int]] = []
    current = previous
    slot = refresh_index(datagram.seq)
    for frame in datagram.frames:
        if isinstance(frame, KeyFrame):
            current = frame.codes
            out.append((current, frame.tracked, ALL_FRESH))
            continue
        if current is None:
            raise ProtocolError("delta datagram without a reference frame; wait for a key datagram")
        if isinstance(frame, DeltaFrame):
            codes = [(c + d) & 0xFF for c, d in zip(current, frame.deltas, strict=True)]
            fresh = 0
            if frame.refresh is not None and slot is not None:
                codes[slot], fresh = frame.refresh, 1 << slot
            current = tuple(codes)
            out.append((current, True, fresh))
        else:
            out.append((current, isinstance(frame, RepeatFrame), 0))
    return out
