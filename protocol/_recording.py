"""Recordings: the Recording value, and reading and writing ``.ifp`` files.

This file knows what a recording holds and how it goes to and from a file (atomically,
through _files.py, bounded by IFP_FILE_LIMIT); the byte layout is _ifp.py's and
_ifp_decoder.py's (docs/protocol.md section 6).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Final

import numpy as np
import numpy.typing as npt

from ._errors import ProtocolError
from ._files import read_input, write_atomic
from ._ifp import (
    EXTRA_LIMIT,
    IFP_MAGIC,
    IFP_VERSION,
    MAX_FPS,
    MAX_GAP_MS,
    MIN_FPS,
    UNITS,
    RecordedFrame,
    RecordingEncoder,
    RecordingEnd,
    RecordingExtra,
    RecordingHeader,
    RecordingItem,
    RecordingTruncated,
    check_fps,
)
from ._ifp_decoder import RecordingDecoder
from ._params import (
    NEUTRAL,
    PARAM_COUNT,
    dequantise,
    quantise,
)

__all__ = [
    "EXTRA_LIMIT",
    "IFP_FILE_LIMIT",
    "IFP_MAGIC",
    "IFP_VERSION",
    "MAX_FPS",
    "MAX_GAP_MS",
    "MIN_FPS",
    "UNITS",
    "Recording",
    "RecordedFrame",
    "RecordingDecoder",
    "RecordingEncoder",
    "RecordingEnd",
    "RecordingExtra",
    "RecordingHeader",
    "RecordingItem",
    "RecordingTruncated",
    "iter_recording_bytes",
    "read_recording",
    "recording_bytes",
    "recording_from_bytes",
    "write_recording",
]

IFP_FILE_LIMIT: Final = 64 * 2**20
"""Largest .ifp file ``read_recording`` reads (bytes): about 4 million frames, 37 h at 30 fps,
or a whole extra record (EXTRA_LIMIT) and the frames of any readable .fap file."""

_FEED: Final = 2**20  # bytes decoded at a time: per-frame objects live one chunk long


@dataclass(frozen=True, eq=False)
class Recording:
    """A recorded parameter stream (docs/architecture.md "Recordings").

    ``codes``: (N, 10) uint8; ``tracked``: (N,) bool (False: no face; the codes then hold
    the last tracked codes, or neutral); ``times``: (N,) float64 seconds from the start,
    non-decreasing, at most MAX_GAP_MS apart (the first at most that after 0), or None for
    ``i / fps``; ``truncated``: read from a file that ended early (every whole frame is
    here); ``extra``: bulk data that travels in the file's extra record, not its header
    (e.g. the unused FAPs of a .fap import, key ``"fap"``), a map with str keys.
    """

    fps: float
    codes: npt.NDArray[np.uint8]
    tracked: npt.NDArray[np.bool_]
    metadata: dict[str, object] = field(default_factory=dict)
    times: npt.NDArray[np.float64] | None = None
    truncated: bool = False
    extra: dict[str, object] = field(default_factory=dict)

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
        for name in ("metadata", "extra"):
            value = getattr(self, name)
            if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
                raise ProtocolError(f"recording {name} must be a dict with str keys")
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
            _check_gaps(times)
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


def _check_gaps(times: npt.NDArray[np.float64]) -> None:
    """ProtocolError if two frames (or the start and the first) are over MAX_GAP_MS apart.

    In whole milliseconds, as the file stores them (so the encoder accepts what passes).
    """
    ms = np.round(times * 1000.0)
    gaps = np.diff(ms, prepend=0.0)
    if len(gaps) and gaps.max() > MAX_GAP_MS:
        index = int(np.argmax(gaps > MAX_GAP_MS))
        after = "the previous frame" if index else "the start"
        raise ProtocolError(
            f"recording frame {index} is at {times[index]:.3f} s, {gaps[index]:.0f} ms after "
            f"{after}; the longest gap is {MAX_GAP_MS} ms"
        )


def iter_recording_bytes(recording: Recording) -> Iterator[bytes]:
    """The .ifp stream of ``recording``: header, one piece per frame, extra and end."""
    encoder = RecordingEncoder(recording.fps, recording.metadata, recording.extra)
    yield encoder.header()
    times = recording.frame_times()
    for codes, tracked, time in zip(recording.codes, recording.tracked, times, strict=True):
        yield encoder.frame(codes, bool(tracked), float(time))
    yield encoder.end()


def recording_bytes(recording: Recording) -> bytes:
    return b"".join(iter_recording_bytes(recording))


def recording_from_bytes(data: bytes) -> Recording:
    """Decode a whole .ifp stream; a stream without its end record gives truncated=True.

    Fed a chunk at a time, so memory is the frames' arrays, not an object per frame.
    """
    decoder = RecordingDecoder()
    codes, tracked, times = bytearray(), bytearray(), []
    view = memoryview(data)
    for start in range(0, max(len(data), 1), _FEED):
        items = decoder.feed(bytes(view[start : start + _FEED]))
        for item in items:
            if isinstance(item, RecordedFrame):
                codes += bytes(item.codes)
                tracked.append(item.tracked)
                times.append(item.time)
    decoder.close()
    header = decoder.header
    assert header is not None  # close() raises otherwise
    count = len(tracked)
    return Recording(
        fps=header.fps,
        codes=np.frombuffer(bytes(codes), dtype=np.uint8).reshape(count, PARAM_COUNT).copy(),
        tracked=np.frombuffer(bytes(tracked), dtype=np.bool_).copy(),
        metadata=header.metadata,
        times=np.array(times, dtype=np.float64),
        truncated=not decoder.finished,
        extra=decoder.extra.data if decoder.extra is not None else {},
    )


def read_recording(path: str | os.PathLike[str]) -> Recording:
    """Read an .ifp file; ProtocolError (naming the file) if it is not a well-formed one.

    A truncated file gives every whole frame and ``truncated=True``. The file is read
    through ``read_input`` with IFP_FILE_LIMIT: a device, a FIFO or a larger file is refused.
    """
    data = read_input(path, "recording", limit=IFP_FILE_LIMIT)
    try:
        return recording_from_bytes(data)
    except ProtocolError as error:
        raise ProtocolError(f"{path}: {error}") from None


def write_recording(path: str | os.PathLike[str], recording: Recording) -> None:
    """Write ``recording`` to ``path`` atomically (temporary file in the same folder + rename).

    A recording the format cannot hold is a ProtocolError naming ``path``; nothing is written.
    """
    try:
        data = recording_bytes(recording)
    except ProtocolError as error:
        raise ProtocolError(f"cannot write recording {path}: {error}") from None
    write_atomic(path, data, "recording")
