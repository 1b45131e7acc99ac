"""FAP-encoded frames: a FAP mask plus 10-bit quantised values, bit-exact and strict.

This file knows the FAP frame body's bit layout (docs/protocol.md "FAP frames"); it knows
nothing about datagram headers, sockets or time, and only _fap.py knows what FAPs mean.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from ._bits import BitReader, BitWriter
from ._datagram import (
    KIND_FAP,
    MAX_FRAMES_PER_DATAGRAM,
    DatagramHeader,
    RawDatagram,
    StreamInfo,
    join_datagram,
    split_datagram,
)
from ._errors import ProtocolError
from ._fap import (
    DEFAULT_CALIBRATION,
    FAP_COUNT,
    FAP_UNITS,
    FaceCalibration,
    faps_from_parameters,
    parameters_from_faps,
)
from ._params import NEUTRAL, dequantise, quantise

__all__ = [
    "FAP_CODE_BITS",
    "FAP_STEPS",
    "STREAM_FAPS",
    "FapBodyDecoder",
    "FapDatagram",
    "FapFrame",
    "check_fap_frame",
    "decode_fap_datagram",
    "decode_fap_frame",
    "encode_fap_datagram",
    "encode_fap_frame",
    "fap_frame_bits",
    "fap_frame_from_parameters",
    "parameters_from_fap_frame",
    "read_fap_frame",
    "write_fap_frame",
]

FAP_CODE_BITS: Final = 10
_CODE_MAX: Final = (1 << (FAP_CODE_BITS - 1)) - 1  # codes run -511..511; -512 is refused
FAP_STEPS: Final[dict[str, int]] = {"IRISD": 4, "ES": 8, "ENS": 4, "MNS": 8, "MW": 2, "AU": 256}
"""One code step of each FAP unit, in FAP units (value = code * step)."""

STREAM_FAPS: Final[tuple[int, ...]] = (19, 20, 21, 22, 33, 34, 50, 51, 52, 53, 54)
"""The inkface set (mask kind 1): what the ten parameters need when the position rides along."""

MASK_EXPLICIT: Final = 0
MASK_STREAM: Final = 1


@dataclass(frozen=True, slots=True)
class FapFrame:
    """One frame of low-level FAPs as a FAP frame body carries it.

    ``faps``: (FAP number 3..68, value in FAP units) in increasing FAP order, each value a
    multiple of its unit's ``FAP_STEPS`` within +-511 steps. ``position``: the pupil
    midpoint as the two 8-bit parameter codes (pupil_x, pupil_y), or None (then a receiver
    derives it from head yaw/pitch, FAPs 49/48, or leaves it neutral).
    """

    faps: tuple[tuple[int, int], ...] = ()
    position: tuple[int, int] | None = None

    def arrays(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
        """(values (68,) int64, mask (68,) bool), column j = FAP j + 1."""
        values = np.zeros(FAP_COUNT, dtype=np.int64)
        mask = np.zeros(FAP_COUNT, dtype=np.bool_)
        for number, value in self.faps:
            values[number - 1] = value
            mask[number - 1] = True
        return values, mask


def _step(number: int) -> int:
    return FAP_STEPS[FAP_UNITS[number - 1]]


def check_fap_frame(frame: FapFrame) -> None:
    """ProtocolError naming the field when ``frame`` cannot be encoded (numbers, steps, range)."""
    previous = 2
    for number, value in frame.faps:
        if not previous < number <= FAP_COUNT:
            raise ProtocolError(
                f"FAP frame lists FAP {number} after FAP {previous}; numbers must "
                f"increase within 3..{FAP_COUNT}"
            )
        step = _step(number)
        if value % step or abs(value // step) > _CODE_MAX:
            raise ProtocolError(
                f"FAP {number} value {value} is not a multiple of its step {step} "
                f"within +-{_CODE_MAX * step}"
            )
        previous = number
    if frame.position is not None and not all(0 <= c <= 255 for c in frame.position):
        raise ProtocolError(f"FAP frame position codes are {frame.position}, each must be 0..255")


def write_fap_frame(writer: BitWriter, frame: FapFrame) -> None:
    """Append ``frame``'s fields (no padding) to ``writer``; ProtocolError if not encodable."""
    check_fap_frame(frame)
    numbers = tuple(number for number, _ in frame.faps)
    kind = MASK_STREAM if numbers == STREAM_FAPS else MASK_EXPLICIT
    writer.write(kind, 2)
    writer.write(0 if frame.position is None else 1, 1)
    writer.write(0, 1)
    if kind == MASK_EXPLICIT:
        mask = 0
        for number in numbers:
            mask |= 1 << (FAP_COUNT - number)
        writer.write(mask, FAP_COUNT)
    for number, value in frame.faps:
        writer.write((value // _step(number)) & ((1 << FAP_CODE_BITS) - 1), FAP_CODE_BITS)
    if frame.position is not None:
        writer.write(frame.position[0], 8)
        writer.write(frame.position[1], 8)


def read_fap_frame(reader: BitReader) -> FapFrame:
    """Read one frame's fields from ``reader`` (the inverse of write_fap_frame), strictly."""
    kind = reader.read(2, "FAP mask kind")
    if kind not in (MASK_EXPLICIT, MASK_STREAM):
        raise ProtocolError(f"FAP mask kind is {kind}, only 0 (explicit) and 1 (inkface set) exist")
    has_position = reader.read(1, "FAP position flag")
    reserved = reader.read(1, "FAP reserved bit")
    if reserved:
        raise ProtocolError("FAP reserved bit is 1, it must be 0")
    numbers = STREAM_FAPS if kind == MASK_STREAM else _read_mask(reader)
    faps = []
    for number in numbers:
        code = reader.read(FAP_CODE_BITS, f"FAP {number} value")
        if code >= 1 << (FAP_CODE_BITS - 1):
            code -= 1 << FAP_CODE_BITS
        if code < -_CODE_MAX:
            raise ProtocolError(f"FAP {number} code is {code}, the limit is -{_CODE_MAX}")
        faps.append((number, code * _step(number)))
    position = None
    if has_position:
        position = (reader.read(8, "FAP position x"), reader.read(8, "FAP position y"))
    return FapFrame(tuple(faps), position)


def _read_mask(reader: BitReader) -> tuple[int, ...]:
    mask = reader.read(FAP_COUNT, "FAP mask")
    numbers = tuple(n for n in range(1, FAP_COUNT + 1) if mask >> (FAP_COUNT - n) & 1)
    if numbers[:1] and numbers[0] <= 2:
        raise ProtocolError(
            f"FAP mask sets FAP {numbers[0]}; high-level FAPs 1 and 2 are not carried in FAP frames"
        )
    if numbers == STREAM_FAPS:
        raise ProtocolError(
            "FAP mask is explicit but equals the inkface set; mask kind 1 is "
            "the only encoding of that set"
        )
    return numbers


def encode_fap_frame(frame: FapFrame) -> bytes:
    """A standalone FAP frame body: the fields, zero-padded to whole bytes."""
    writer = BitWriter()
    write_fap_frame(writer, frame)
    return writer.getvalue()


def decode_fap_frame(data: bytes) -> FapFrame:
    """Inverse of encode_fap_frame; ProtocolError for anything it would not produce."""
    reader = BitReader(bytes(data), "FAP frame body")
    frame = read_fap_frame(reader)
    reader.check_padding()
    return frame


def fap_frame_bits(frame: FapFrame) -> int:
    """Bits of ``frame``'s fields before padding (4 + [68] + 10 per FAP + [16])."""
    numbers = tuple(number for number, _ in frame.faps)
    mask = 0 if numbers == STREAM_FAPS else FAP_COUNT
    return 4 + mask + FAP_CODE_BITS * len(numbers) + (0 if frame.position is None else 16)


def fap_frame_from_parameters(
    params: npt.ArrayLike,
    calibration: FaceCalibration = DEFAULT_CALIBRATION,
    faps: tuple[int, ...] = STREAM_FAPS,
    position: bool = True,
) -> FapFrame:
    """Physical parameters (10,) -> a FapFrame carrying ``faps`` (quantised, saturating).

    With ``position`` the pupil midpoint rides along as its two 8-bit codes.
    """
    p = np.asarray(params, dtype=np.float64)
    values, _ = faps_from_parameters(p, calibration)
    carried = []
    for number in faps:
        step = _step(number)
        code = int(np.clip(np.floor(values[number - 1] / step + 0.5), -_CODE_MAX, _CODE_MAX))
        carried.append((number, code * step))
    codes = quantise(p)
    where = (int(codes[0]), int(codes[1])) if position else None
    return FapFrame(tuple(carried), where)


def parameters_from_fap_frame(
    frame: FapFrame, calibration: FaceCalibration = DEFAULT_CALIBRATION
) -> npt.NDArray[np.float64]:
    """FapFrame -> physical parameters (10,) float64; the carried position wins over FAPs 48/49."""
    values, mask = frame.arrays()
    params = parameters_from_faps(values, mask, calibration)
    if frame.position is not None:
        codes = np.zeros(10, dtype=np.uint8)
        codes[:2] = frame.position
        params[:2] = dequantise(codes)[:2]
    return params


@dataclass(frozen=True, slots=True)
class FapDatagram:
    """A FAP-frame datagram (payload kind 1 of datagram format v1), field for field.

    ``frames``: 1..8 frames, None where the sender had no face. Every FAP frame stands
    alone (no deltas), so any datagram decodes without the ones before it; ``stream``
    (a key datagram) carries fps, frame clock and timestamp as for parameter frames.
    """

    seq: int
    frames: tuple[FapFrame | None, ...]
    stream: StreamInfo | None = None
    auth_tag: bytes | None = None


def encode_fap_datagram(datagram: FapDatagram) -> bytes:
    """Bytes of a FAP datagram: v1 header (kind 1), [stream block], body, [auth tag]."""
    count = len(datagram.frames)
    if not 1 <= count <= MAX_FRAMES_PER_DATAGRAM:
        raise ProtocolError(f"field count is {count}, it must be 1..{MAX_FRAMES_PER_DATAGRAM}")
    writer = BitWriter()
    for frame in datagram.frames:
        writer.write(0 if frame is None else 1, 1)
        if frame is not None:
            write_fap_frame(writer, frame)
    header = DatagramHeader(
        kind=KIND_FAP,
        auth=datagram.auth_tag is not None,
        key=datagram.stream is not None,
        count=count,
        seq=datagram.seq,
    )
    return join_datagram(RawDatagram(header, datagram.stream, writer.getvalue(), datagram.auth_tag))


def _read_body(body: bytes, count: int) -> tuple[FapFrame | None, ...]:
    reader = BitReader(body, "FAP datagram body")
    frames = []
    for index in range(count):
        tracked = reader.read(1, f"frame {index} tracked")
        frames.append(read_fap_frame(reader) if tracked else None)
    reader.check_padding()
    return tuple(frames)


def decode_fap_datagram(data: bytes) -> FapDatagram:
    """Parse a FAP datagram strictly; ``encode_fap_datagram(decode_fap_datagram(b)) == b``."""
    raw = split_datagram(data)
    if raw.header.kind != KIND_FAP:
        raise ProtocolError(
            f"field kind is {raw.header.kind}, this decoder reads kind {KIND_FAP} (FAP frames)"
        )
    return FapDatagram(
        raw.header.seq, _read_body(raw.body, raw.header.count), raw.stream, raw.auth_tag
    )


class FapBodyDecoder:
    """A ReceiverSession body decoder for payload kind 1: FAP frames -> (codes, tracked).

    Use ``ReceiverSession(body_decoders={KIND_FAP: FapBodyDecoder(calibration)})``. A frame
    without a face gets the codes of the last tracked frame this decoder produced (neutral
    before the first), as a held parameter frame does.
    """

    def __init__(self, calibration: FaceCalibration = DEFAULT_CALIBRATION) -> None:
        self.calibration = calibration
        self._last: tuple[int, ...] = tuple(int(c) for c in quantise(NEUTRAL))

    def __call__(self, raw: RawDatagram) -> list[tuple[tuple[int, ...], bool]]:
        out = []
        for frame in _read_body(raw.body, raw.header.count):
            if frame is not None:
                codes = quantise(parameters_from_fap_frame(frame, self.calibration))
                self._last = tuple(int(c) for c in codes)
            out.append((self._last, frame is not None))
        return out
