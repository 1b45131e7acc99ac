"""OpenSeeFace tracking datagrams: the 1785-byte per-face record, decoded and encoded.

OpenSeeFace (github.com/emilianavt/OpenSeeFace, ``facetracker.py``) sends one UDP
datagram per video frame in which it tracks at least one face, by default to port 11573.
The datagram is the concatenation of one fixed-size record per tracked face. Each field is
packed separately with a native ``struct`` format on x86-64, so everything is
little-endian with no padding:

======  =================  ==========================================================
offset  type               field
======  =================  ==========================================================
0       float64            ``time``: ``time.time()`` when the tracker read the frame
8       int32              ``face_id`` (0, 1, ... plus ``--face-id-offset``)
12      float32 x2         frame width, height in pixels
20      float32 x2         eye open, (right eye, left eye) of the person; 1 = open
28      uint8              ``success``: 1 if the PnP head-pose fit succeeded
29      float32            PnP reprojection error in pixels
33      float32 x4         quaternion (x, y, z, w)
49      float32 x3         euler angles in degrees (``cv2.RQDecomp3x3``)
61      float32 x3         translation
73      float32 x68        per-point confidence
345     float32 x68 x2     68 landmarks as (x, y) pixel pairs (66 face points + 2 pupils)
889     float32 x70 x3     70 3-D points as (x, -y, -z)
1729    float32 x14        features (:data:`OSF_FEATURE_NAMES` order)
1785                       end of record
======  =================  ==========================================================

The same size is hard-coded in the project's Unity receiver (``Unity/OpenSee.cs``), which
accepts a datagram only when its length is a multiple of it; so do we. The landmark
numbering (OSF 68) is described in ``sender/landmarks.py`` and in the reference data's
README; turning a record into the ten parameters needs that geometry and is done by
``protocol.parameters_from_osf`` (protocol/ never imports sender/).

Decoding is strict: a record that is not what a real tracker sends raises
:class:`ProtocolError` naming the record, the field, the value and the limit. This file is
pure: no sockets, no clock.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from ._errors import ProtocolError

__all__ = [
    "OSF_FEATURE_NAMES",
    "OSF_MAX_DATAGRAM",
    "OSF_MAX_FRAME_SIZE",
    "OSF_PORT",
    "OSF_RECORD_SIZE",
    "OsfRecord",
    "decode_osf",
    "encode_osf",
]

OSF_PORT: Final = 11573
"""OpenSeeFace's default UDP port (``facetracker.py -p``)."""

OSF_RECORD_SIZE: Final = 1785
"""Bytes per face record; a datagram holds a whole number of them."""

OSF_MAX_DATAGRAM: Final = 65507
"""The longest UDP payload over IPv4; a longer "datagram" cannot have come off a socket."""

OSF_MAX_FRAME_SIZE: Final = 16384
"""Largest frame width or height (pixels) accepted; a bigger one is a corrupt record."""

OSF_FEATURE_NAMES: Final = (
    "eye_l",
    "eye_r",
    "eyebrow_steepness_l",
    "eyebrow_updown_l",
    "eyebrow_quirk_l",
    "eyebrow_steepness_r",
    "eyebrow_updown_r",
    "eyebrow_quirk_r",
    "mouth_corner_updown_l",
    "mouth_corner_inout_l",
    "mouth_corner_updown_r",
    "mouth_corner_inout_r",
    "mouth_open",
    "mouth_wide",
)
"""The 14 adaptive feature values in packet order (OpenSeeFace ``tracker.py``)."""

_POINTS: Final = 68
_POINTS_3D: Final = 70

# One record as a numpy structured type with explicit offsets: little-endian, unaligned.
# fmt: off
_RECORD: Final = np.dtype(
    {
        "names": [
            "time", "face_id", "size", "eye_open", "success", "pnp_error", "quaternion",
            "euler", "translation", "confidence", "landmarks", "points3d", "features",
        ],
        "formats": [
            "<f8", "<i4", ("<f4", (2,)), ("<f4", (2,)), "u1", "<f4", ("<f4", (4,)),
            ("<f4", (3,)), ("<f4", (3,)), ("<f4", (_POINTS,)), ("<f4", (_POINTS, 2)),
            ("<f4", (_POINTS_3D, 3)), ("<f4", (len(OSF_FEATURE_NAMES),)),
        ],
        "offsets": [0, 8, 12, 20, 28, 29, 33, 49, 61, 73, 345, 889, 1729],
        "itemsize": OSF_RECORD_SIZE,
    }
)
# fmt: on

F32 = npt.NDArray[np.float32]


@dataclass(frozen=True, slots=True, eq=False)
class OsfRecord:
    """One tracked face of one OpenSeeFace datagram, field for field as on the wire.

    Arrays are float32 (the wire type) and read-only. ``landmarks[i] = (x, y)`` in pixels of
    the original frame, origin top-left; 66 and 67 are the person's right and left pupils.
    ``eye_open`` and ``features`` are OpenSeeFace's adaptive signals, not measurements.
    Equality compares every field bit for bit (:meth:`same_as`); build one by hand for
    tests or replay and :func:`encode_osf` it.
    """

    time: float
    face_id: int
    width: float
    height: float
    eye_open: F32  # (2,) right eye, left eye
    success: bool
    pnp_error: float
    quaternion: F32  # (4,) x, y, z, w
    euler: F32  # (3,) degrees
    translation: F32  # (3,)
    confidence: F32  # (68,)
    landmarks: F32  # (68, 2) x, y pixels
    points3d: F32  # (70, 3) as packed: x, -y, -z
    features: F32  # (14,) in OSF_FEATURE_NAMES order

    @property
    def frame_size(self) -> tuple[int, int]:
        """(width, height) of the tracked frame in whole pixels."""
        return int(self.width), int(self.height)

    def feature(self, name: str) -> float:
        """One feature value by its :data:`OSF_FEATURE_NAMES` name."""
        try:
            return float(self.features[OSF_FEATURE_NAMES.index(name)])
        except ValueError:
            raise ProtocolError(
                f"unknown OpenSeeFace feature {name!r}; known: {', '.join(OSF_FEATURE_NAMES)}"
            ) from None

    def same_as(self, other: OsfRecord) -> bool:
        """True when both records encode to the same bytes."""
        return encode_osf([self]) == encode_osf([other])


def _check_range(
    index: int, field: str, values: npt.NDArray[np.floating], low: float, high: float
) -> None:
    """Every value finite and within [low, high], else a ProtocolError naming the first bad one."""
    flat = np.asarray(values, dtype=np.float64).reshape(-1)
    bad = ~(np.isfinite(flat) & (flat >= low) & (flat <= high))
    if bad.any():
        at = int(np.argmax(bad))
        where = f"{field}[{at}]" if flat.size > 1 else field
        limit = (
            "finite"
            if np.isinf(low) and np.isinf(high)
            else f"finite and within [{low:g}, {high:g}]"
        )
        raise ProtocolError(
            f"OpenSeeFace record {index}: {where} is {float(flat[at])!r}, must be {limit}"
        )


def _check_finite(index: int, field: str, values: npt.NDArray[np.floating]) -> None:
    _check_range(index, field, values, -np.inf, np.inf)


def _validate(index: int, row: np.void) -> None:
    time = float(row["time"])
    if not np.isfinite(time) or time < 0.0:
        raise ProtocolError(
            f"OpenSeeFace record {index}: time is {time!r}, must be finite and >= 0"
        )
    size = np.asarray(row["size"], dtype=np.float64)
    for axis, name in enumerate(("width", "height")):
        value = float(size[axis])
        if not (
            np.isfinite(value) and 1.0 <= value <= OSF_MAX_FRAME_SIZE and value == np.floor(value)
        ):
            raise ProtocolError(
                f"OpenSeeFace record {index}: frame {name} is {value!r} px, "
                f"must be a whole number in 1..{OSF_MAX_FRAME_SIZE}"
            )
    _check_range(index, "eye_open", row["eye_open"], 0.0, 1.0)
    success = int(row["success"])
    if success > 1:
        raise ProtocolError(f"OpenSeeFace record {index}: success is {success}, must be 0 or 1")
    _check_range(index, "pnp_error", row["pnp_error"], 0.0, np.inf)
    for field in ("quaternion", "euler", "translation", "confidence", "points3d", "features"):
        _check_finite(index, field, row[field])
    # Landmarks may stray off the frame a little (the crop can overhang the edge), never by
    # more than a whole frame: that is a corrupt record.
    landmarks = np.asarray(row["landmarks"], dtype=np.float64)
    for axis, (name, extent) in enumerate((("x", size[0]), ("y", size[1]))):
        column = landmarks[:, axis]
        bad = ~(np.isfinite(column) & (column >= -extent) & (column <= 2.0 * extent))
        if bad.any():
            at = int(np.argmax(bad))
            raise ProtocolError(
                f"OpenSeeFace record {index}: landmarks[{at}].{name} is {float(column[at])!r} px, "
                f"must be finite and within [{-extent:g}, {2.0 * extent:g}] "
                f"for a {size[0]:g}x{size[1]:g} frame"
            )


def _readonly(array: npt.NDArray[np.float32]) -> F32:
    copy = np.array(array, dtype=np.float32, copy=True)
    copy.setflags(write=False)
    return copy


def decode_osf(datagram: bytes | bytearray | memoryview) -> list[OsfRecord]:
    """All face records of one OpenSeeFace datagram, in packet order.

    ProtocolError when the length is not a positive multiple of :data:`OSF_RECORD_SIZE`
    (or exceeds a UDP datagram) or when any field of any record is out of its range: NaN or
    infinite values anywhere, a negative time or PnP error, eye-open values outside [0, 1],
    ``success`` other than 0/1, a frame size that is not a whole number of pixels in
    1..16384, a landmark more than one frame size off the frame.
    """
    data = bytes(datagram)
    length = len(data)
    if length == 0 or length % OSF_RECORD_SIZE != 0:
        raise ProtocolError(
            f"OpenSeeFace datagram is {length} bytes, "
            f"must be a positive multiple of {OSF_RECORD_SIZE}"
        )
    if length > OSF_MAX_DATAGRAM:
        raise ProtocolError(
            f"OpenSeeFace datagram is {length} bytes, "
            f"longer than the largest UDP datagram ({OSF_MAX_DATAGRAM})"
        )
    rows = np.frombuffer(data, dtype=_RECORD)
    records = []
    for index, row in enumerate(rows):
        with np.errstate(all="ignore"):  # signalling NaNs from the wire warn when widened
            _validate(index, row)
        size = row["size"]
        records.append(
            OsfRecord(
                time=float(row["time"]),
                face_id=int(row["face_id"]),
                width=float(size[0]),
                height=float(size[1]),
                eye_open=_readonly(row["eye_open"]),
                success=bool(row["success"]),
                pnp_error=float(row["pnp_error"]),
                quaternion=_readonly(row["quaternion"]),
                euler=_readonly(row["euler"]),
                translation=_readonly(row["translation"]),
                confidence=_readonly(row["confidence"]),
                landmarks=_readonly(row["landmarks"]),
                points3d=_readonly(row["points3d"]),
                features=_readonly(row["features"]),
            )
        )
    return records


def _put(rows: npt.NDArray[np.void], index: int, field: str, value: npt.ArrayLike) -> None:
    target = rows[field][index]
    array = np.asarray(value, dtype=np.float64)
    expected = np.shape(target)
    if array.shape != expected:
        raise ProtocolError(
            f"OpenSeeFace record {index}: {field} has shape {array.shape}, expected {expected}"
        )
    rows[field][index] = array


def encode_osf(records: Sequence[OsfRecord]) -> bytes:
    """One OpenSeeFace datagram holding ``records`` (the inverse of :func:`decode_osf`).

    The result is checked by decoding it, so an out-of-range record raises the same
    ProtocolError a receiver would; ``encode_osf(decode_osf(b)) == b`` for every accepted b.
    """
    if not records:
        raise ProtocolError("an OpenSeeFace datagram needs at least one face record")
    if len(records) * OSF_RECORD_SIZE > OSF_MAX_DATAGRAM:
        raise ProtocolError(
            f"{len(records)} face records are {len(records) * OSF_RECORD_SIZE} bytes, "
            f"more than one UDP datagram ({OSF_MAX_DATAGRAM})"
        )
    rows = np.zeros(len(records), dtype=_RECORD)
    with np.errstate(all="ignore"):  # a value too big for float32 becomes inf, refused below
        _fill(rows, records)
    data = rows.tobytes()
    decode_osf(data)
    return data


def _fill(rows: npt.NDArray[np.void], records: Sequence[OsfRecord]) -> None:
    for index, record in enumerate(records):
        if not -(2**31) <= record.face_id < 2**31:
            raise ProtocolError(
                f"OpenSeeFace record {index}: face_id is {record.face_id}, must fit in int32"
            )
        rows["time"][index] = record.time
        rows["face_id"][index] = record.face_id
        _put(rows, index, "size", (record.width, record.height))
        _put(rows, index, "eye_open", record.eye_open)
        rows["success"][index] = 1 if record.success else 0
        rows["pnp_error"][index] = record.pnp_error
        for field in (
            "quaternion",
            "euler",
            "translation",
            "confidence",
            "landmarks",
            "points3d",
            "features",
        ):
            _put(rows, index, field, getattr(record, field))
