""".fap sequences <-> .ifp recordings (the ten parameters as 8-bit codes).

This file knows how a FapSequence becomes a Recording and back, keeping the FAPs we do
not use in the recording's extra data (per frame, so never in the 64 KiB header), and
which of the two readers a recording file needs; it knows nothing about text layout or
time.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Final

import numpy as np
import numpy.typing as npt

from ._errors import ProtocolError
from ._fap import (
    DEFAULT_CALIBRATION,
    FAP_COUNT,
    PARAMETER_FAPS,
    FaceCalibration,
    faps_from_parameters,
    parameters_from_faps,
)
from ._fap_file import VALUE_LIMIT, FapSequence, read_fap
from ._params import NEUTRAL, quantise
from ._recording import Recording, read_recording

__all__ = [
    "fap_from_recording",
    "read_any_recording",
    "read_fap_recording",
    "recording_calibration",
    "recording_from_fap",
]

META_FAP: Final = "fap"
"""Recording metadata key: the header fields and calibration of a .fap import; and
recording extra key: its unused FAPs (an import before issue 22 kept them in the
metadata, under ``"extra"``; they are read from there too)."""

_UNUSED: Final = tuple(n for n in range(1, FAP_COUNT + 1) if n not in PARAMETER_FAPS)


Adjust = Callable[[npt.NDArray[np.float64]], npt.NDArray[np.float64]]
"""A map of (N, 10) physical parameters onto (N, 10), e.g. a tracker profile's normalise."""


def _codes(
    sequence: FapSequence, calibration: FaceCalibration, adjust: Adjust | None
) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.bool_]]:
    """(N, 10) codes and (N,) tracked; a frame with an empty mask holds the previous codes."""
    params = parameters_from_faps(sequence.values, sequence.mask, calibration)
    if adjust is not None:
        params = np.asarray(adjust(params), dtype=np.float64).reshape(params.shape)
    codes = quantise(params) if len(sequence) else np.zeros((0, 10), dtype=np.uint8)
    tracked: npt.NDArray[np.bool_] = np.asarray(sequence.mask.any(axis=1), dtype=np.bool_)
    previous = quantise(NEUTRAL)
    for index in range(len(sequence)):
        if tracked[index]:
            previous = codes[index]
        else:
            codes[index] = previous
    return codes, tracked


def _extra(sequence: FapSequence) -> dict[str, object]:
    columns = [n - 1 for n in _UNUSED]
    return {
        "faps": list(_UNUSED),
        "mask": np.packbits(sequence.mask[:, columns], axis=None).tobytes(),
        "values": sequence.values[:, columns].astype("<i4").tobytes(),
        "viseme": sequence.viseme.astype("<i4").tobytes(),
        "expression": sequence.expression.astype("<i4").tobytes(),
    }


def recording_from_fap(
    sequence: FapSequence,
    calibration: FaceCalibration | None = None,
    source: str = "",
    adjust: Adjust | None = None,
) -> Recording:
    """A FapSequence as a Recording, unused FAPs in metadata.

    A frame whose mask is empty is untracked (it holds the previous codes); every other
    frame is tracked. ``adjust`` maps the converted parameters before quantisation; the
    calibration is stored in the metadata (for ``fap_from_recording``) only without one.
    """
    calibration = calibration or DEFAULT_CALIBRATION
    codes, tracked = _codes(sequence, calibration, adjust)
    meta: dict[str, object] = {
        "version": sequence.version,
        "name": sequence.name,
        "first_frame": sequence.first_frame,
    }
    if adjust is None:  # an adjusted import pairs with its adjust, not with this alone
        meta["calibration"] = calibration.to_metadata()
    metadata: dict[str, object] = {"source": source or f"fap:{sequence.name}", META_FAP: meta}
    return Recording(
        fps=float(sequence.fps),
        codes=codes,
        tracked=tracked,
        metadata=metadata,
        extra={META_FAP: _extra(sequence)},
    )


def read_fap_recording(
    path: str | os.PathLike[str], calibration: FaceCalibration | None = None
) -> Recording:
    """Read a ``.fap`` file as a Recording (what ``inkface render``/``receive`` use for .fap).

    ProtocolError naming the file when it is malformed or cannot be a recording.
    """
    sequence = read_fap(path)
    try:
        return recording_from_fap(sequence, calibration, source=os.fspath(path))
    except ProtocolError as error:
        raise ProtocolError(f"{os.fspath(path)}: {error}") from None


def read_any_recording(path: str | os.PathLike[str]) -> Recording:
    """Read a parameter recording: a ``.fap`` file (by its extension, any case) through
    ``read_fap_recording``, anything else as an ``.ifp`` through ``read_recording``.

    Each reader keeps its own bounded read (FAP_FILE_LIMIT, IFP_FILE_LIMIT) and its errors:
    FileError for a missing or unreadable path, InputRefused for a device, FIFO or an
    oversized file, ProtocolError naming the file when it is malformed. A truncated
    ``.ifp`` gives its whole frames with ``truncated=True`` (the caller says so).
    """
    if Path(path).suffix.lower() == ".fap":
        return read_fap_recording(path)
    return read_recording(path)


def _stored(recording: Recording) -> Mapping[str, object] | None:
    meta = recording.metadata.get(META_FAP)
    return meta if isinstance(meta, Mapping) else None


def recording_calibration(recording: Recording) -> FaceCalibration | None:
    """The calibration a .fap import used (stored in its metadata), if any."""
    meta = _stored(recording)
    if meta is None or "calibration" not in meta:
        return None
    return FaceCalibration.from_metadata(meta["calibration"])


def _restore(
    sequence_mask: npt.NDArray[np.bool_], values: npt.NDArray[np.int64], extra: object, frames: int
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Put the unused FAPs from ``extra`` back into mask/values; returns (viseme, expression)."""
    viseme = np.zeros((frames, 4), dtype=np.int64)
    expression = np.zeros((frames, 6), dtype=np.int64)
    if not isinstance(extra, Mapping):
        return viseme, expression
    try:
        numbers = [_whole(n, "fap.extra.faps") for n in extra["faps"]]
        columns = [n - 1 for n in numbers]
        if any(n in PARAMETER_FAPS or not 1 <= n <= FAP_COUNT for n in numbers):
            raise ValueError(f"FAP numbers {numbers}")
        bits = np.unpackbits(np.frombuffer(extra["mask"], dtype=np.uint8))
        mask = bits[: frames * len(columns)].reshape(frames, len(columns)).astype(np.bool_)
        stored = np.frombuffer(extra["values"], dtype="<i4").reshape(frames, len(columns))
        viseme = np.frombuffer(extra["viseme"], dtype="<i4").reshape(frames, 4).astype(np.int64)
        expression = np.frombuffer(extra["expression"], "<i4").reshape(frames, 6).astype(np.int64)
    except (KeyError, TypeError, ValueError, OverflowError) as error:
        raise ProtocolError(f"recording metadata 'fap.extra' is malformed: {error}") from None
    sequence_mask[:, columns] = mask
    values[:, columns] = np.where(mask, stored, 0)
    return viseme, expression


def fap_from_recording(
    recording: Recording,
    calibration: FaceCalibration | None = None,
    name: str | None = None,
    adjust: Adjust | None = None,
) -> FapSequence:
    """A Recording as a FapSequence: every tracked frame gets the PARAMETER_FAPS mask,
    an untracked frame an empty mask; FAPs kept from a .fap import come back unchanged.

    Calibration: ``calibration``, else the one stored by a .fap import, else the default.
    ``adjust`` maps the recording's parameters before they are converted.
    """
    calibration = calibration or recording_calibration(recording) or DEFAULT_CALIBRATION
    frames = len(recording.codes)
    params = recording.parameters()
    if adjust is not None:
        params = np.asarray(adjust(params), dtype=np.float64).reshape(params.shape)
    values, mask = faps_from_parameters(params, calibration)
    values = np.array(values.reshape(frames, FAP_COUNT), dtype=np.int64)
    mask = np.array(np.broadcast_to(mask, (frames, FAP_COUNT)), dtype=np.bool_)
    tracked = np.asarray(recording.tracked, dtype=np.bool_)
    mask[~tracked] = False
    meta = _stored(recording) or {}
    extra = recording.extra.get(META_FAP, meta.get("extra"))
    viseme, expression = _restore(mask, values, extra, frames)
    return FapSequence(
        fps=float(recording.fps),
        mask=mask,
        values=np.where(mask, values, 0),
        name=name if name is not None else _text(meta, "name", "inkface"),
        version=_text(meta, "version", "2.1"),
        first_frame=_first_frame(meta, frames),
        viseme=viseme,
        expression=expression,
    )


def _whole(value: object, field: str) -> int:
    """``value`` if it is an int (not a bool); ValueError naming ``field`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{field} holds {value!r:.40}, not an integer")
    return value


def _text(meta: Mapping[str, object], key: str, default: str) -> str:
    value = meta.get(key, default)
    if not isinstance(value, str):
        raise ProtocolError(
            f"recording metadata 'fap.{key}' is {type(value).__name__} {value!r:.40}, "
            "it must be a string"
        )
    return value


def _first_frame(meta: Mapping[str, object], frames: int) -> int:
    """The stored first frame number: an integer such that every frame number fits a .fap."""
    value = meta.get("first_frame", 0)
    highest = VALUE_LIMIT - max(frames - 1, 0)
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= highest:
        raise ProtocolError(
            f"recording metadata 'fap.first_frame' is {value!r:.40}, "
            f"it must be an integer in 0..{highest}"
        )
    return value
