"""Recordings: the Recording value, and reading and writing ``.ifp`` files.

This file knows what a recording holds and how it goes to and from a file (atomically);
the byte layout is _ifp.py's (docs/protocol.md section 6). read_recording and
write_recording are the only functions in protocol/ that touch the file system.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ._errors import ProtocolError
from ._files import read_input, write_atomic
from ._ifp import (
    IFP_MAGIC,
    IFP_VERSION,
    UNITS,
    RecordedFrame,
    RecordingDecoder,
    RecordingEncoder,
    RecordingEnd,
    RecordingHeader,
    RecordingItem,
    RecordingTruncated,
    check_fps,
)
from ._params import NEUTRAL, PARAM_COUNT, dequantise, quantise

__all__ = [
    "IFP_MAGIC",
    "IFP_VERSION",
    "UNITS",
    "Recording",
    "RecordedFrame",
    "RecordingDecoder",
    "RecordingEncoder",
    "RecordingEnd",
    "RecordingHeader",
    "RecordingItem",
    "RecordingTruncated",
    "iter_recording_bytes",
    "read_recording",
    "recording_bytes",
    "recording_from_bytes",
    "write_recording",
]


@dataclass(frozen=True, eq=False)
class Recording:
    """A recorded parameter stream (docs/architecture.md "Recordings").

    ``codes``: (N, 10) uint8; ``tracked``: (N,) bool (False: no face; the codes then hold
    the last tracked codes, or neutral); ``times``: (N,) float64 seconds from the start,
    non-decreasing, or None for ``i / fps``; ``truncated``: read from a file that ended
    early (every whole frame is here).
    """

    fps: float
    codes: npt.NDArray[np.uint8]
    tracked: npt.NDArray[np.bool_]
    metadata: dict[str, object] = field(default_factory=dict)
    times: npt.NDArray[np.float64] | None = None
    truncated: bool = False

    def __post_init__(self) -> None:
        check_fps(self.fps)
        codes = np.asarray(self.codes)
        if codes.ndim != 2 or codes.shape[1] != PARAM_COUNT:
            raise ProtocolError(
                f"recording codes have shape {codes.shape}, expected (N, {PARAM_COUNT})"
            )
        if codes.dtype != np.uint8:
            if not np.issubdtype(codes.dtype, np.integer) or (
                codes.size and (codes.min() < 0 or codes.max() > 255)
            ):
                raise ProtocolError(
                    f"recording codes are {codes.dtype}, they must be integers 0..255"
                )
            codes = codes.astype(np.uint8)
        tracked = np.asarray(self.tracked, dtype=np.bool_)
        if tracked.shape != (len(codes),):
            raise ProtocolError(
                f"recording tracked has shape {tracked.shape}, expected ({len(codes)},)"
            )
        if not isinstance(self.metadata, dict) or not all(
            isinstance(k, str) for k in self.metadata
        ):
            raise ProtocolError("recording metadata must be a dict with str keys")
        object.__setattr__(self, "codes", codes)
        object.__setattr__(self, "tracked", tracked)
        if self.times is not None:
            times = np.asarray(self.times, dtype=np.float64)
            if times.shape != (len(codes),):
                raise ProtocolError(
                    f"recording times have shape {times.shape}, expected ({len(codes)},)"
                )
            if len(times) and (
                not np.isfinite(times).all() or times[0] < 0 or (np.diff(times) < 0).any()
            ):
                raise ProtocolError("recording times must be finite, >= 0 and non-decreasing")
            object.__setattr__(self, "times", times)

    def __len__(self) -> int:
        return len(self.codes)

    def parameters(self) -> npt.NDArray[np.float64]:
        """(N, 10) float64 physical values (dequantised codes)."""
        return dequantise(self.codes)

    def frame_times(self) -> npt.NDArray[np.float64]:
        """(N,) seconds from the start: ``times``, or ``i / fps`` when there are none."""
        if self.times is not None:
            return self.times
        return np.arange(len(self.codes), dtype=np.float64) / self.fps

    @classmethod
    def from_parameters(
        cls,
        fps: float,
        parameters: npt.ArrayLike,
        tracked: npt.ArrayLike | None = None,
        metadata: dict[str, object] | None = None,
        times: npt.ArrayLike | None = None,
    ) -> Recording:
        """Quantise (N, 10) physical values; rows with NaN (or tracked False) are untracked
        and hold the last tracked codes (neutral before the first)."""
        values = np.asarray(parameters, dtype=np.float64)
        if values.ndim != 2 or values.shape[1] != PARAM_COUNT:
            raise ProtocolError(
                f"parameters have shape {values.shape}, expected (N, {PARAM_COUNT})"
            )
        ok = np.asarray(~np.isnan(values).any(axis=1), dtype=np.bool_)
        flags = ok if tracked is None else np.logical_and(np.asarray(tracked, dtype=np.bool_), ok)
        if flags.shape != (len(values),):
            raise ProtocolError(f"tracked has shape {flags.shape}, expected ({len(values)},)")
        codes = np.empty(values.shape, dtype=np.uint8)
        last = quantise(NEUTRAL)
        for i in range(len(values)):
            if flags[i]:
                last = quantise(values[i])
            codes[i] = last
        return cls(
            fps=fps,
            codes=codes,
            tracked=flags,
            metadata=dict(metadata or {}),
            times=None if times is None else np.asarray(times, dtype=np.float64),
        )


def iter_recording_bytes(recording: Recording) -> Iterator[bytes]:
    """The .ifp stream of ``recording``: header, one piece per frame, end."""
    encoder = RecordingEncoder(recording.fps, recording.metadata)
    yield encoder.header()
    times = recording.frame_times()
    for codes, tracked, time in zip(recording.codes, recording.tracked, times, strict=True):
        yield encoder.frame(codes, bool(tracked), float(time))
    yield encoder.end()


def recording_bytes(recording: Recording) -> bytes:
    return b"".join(iter_recording_bytes(recording))


def recording_from_bytes(data: bytes) -> Recording:
    """Decode a whole .ifp stream; a stream without its end record gives truncated=True."""
    decoder = RecordingDecoder()
    items = decoder.feed(data) + decoder.close()
    frames = [item for item in items if isinstance(item, RecordedFrame)]
    header = decoder.header
    assert header is not None  # close() raises otherwise
    codes = np.array([f.codes for f in frames], dtype=np.uint8).reshape(len(frames), PARAM_COUNT)
    return Recording(
        fps=header.fps,
        codes=codes,
        tracked=np.array([f.tracked for f in frames], dtype=np.bool_),
        metadata=header.metadata,
        times=np.array([f.time for f in frames], dtype=np.float64),
        truncated=not decoder.finished,
    )


def read_recording(path: str | os.PathLike[str]) -> Recording:
    """Read an .ifp file; ProtocolError (naming the file) if it is not a well-formed one.

    A truncated file gives every whole frame and ``truncated=True``.
    """
    data = read_input(path, "recording")
    try:
        return recording_from_bytes(data)
    except ProtocolError as error:
        raise ProtocolError(f"{path}: {error}") from None


def write_recording(path: str | os.PathLike[str], recording: Recording) -> None:
    """Write ``recording`` to ``path`` atomically (temporary file in the same folder + rename)."""
    write_atomic(path, recording_bytes(recording), "recording")
