"""``send --record``: the frames sent, written to an ``.ifp`` file as they go.

This file knows the recording file (open at start, appended, flushed when told, closed
with its end record); the bytes are ``protocol.RecordingEncoder``'s, and when to flush is
the daemon's (it owns the clock). A run killed with SIGKILL leaves a recording without
its end record, which reads back (``Recording.truncated``) up to the last flush.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import numpy.typing as npt

from inkface.protocol import FileError, ProtocolError, RecordingEncoder, check_output

__all__ = ["RecordFile", "check_record_path"]


def check_record_path(path: str | os.PathLike[str]) -> Path:
    """FileError (one line, naming ``path``) unless a recording can be written there."""
    target = check_output(path, "recording")
    folder = target.parent if str(target.parent) else Path(".")
    if target.exists() and not os.access(target, os.W_OK):
        raise FileError(f"cannot write recording {target}: it is not writable")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise FileError(f"cannot write recording {target}: folder {folder} is not writable")
    return target


class RecordFile:
    """An ``.ifp`` recording written as it goes; FileError naming ``path`` for any failure.

    Created (replacing a file there) with its header at once. ``frame()`` adds a frame
    record to a buffer, ``flush()`` hands the buffer to the OS (what a kill keeps),
    ``close()`` adds the end record and syncs, ``discard()`` removes the file. Idempotent
    ``close``/``discard``. After a write error (a full disk) the file is given up as it
    is: a truncated recording of the frames flushed before.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        fps: float,
        metadata: Mapping[str, object] | None = None,
    ) -> None:
        self.path = check_record_path(path)
        try:
            self._encoder = RecordingEncoder(fps, metadata)
        except ProtocolError as error:
            raise ProtocolError(f"cannot write recording {self.path}: {error}") from None
        self._pending = bytearray(self._encoder.header())
        flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC
        try:
            self._fd = os.open(self.path, flags, 0o644)
        except OSError as error:
            raise self._error(error) from None
        self.frames = 0
        self.flush()

    def frame(self, codes: npt.NDArray[np.uint8], tracked: bool) -> None:
        """One more frame (at frame-count / fps); kept in memory until ``flush()``."""
        if self._fd < 0:
            return  # given up after an error, or closed
        self._pending += self._encoder.frame(codes, tracked)
        self.frames += 1

    def flush(self) -> None:
        """Write what is buffered (the OS has it: a killed process loses none of it)."""
        if self._fd < 0:
            return
        try:
            while self._pending:
                written = os.write(self._fd, self._pending)
                del self._pending[:written]
        except OSError as error:
            raise self._error(error) from None

    def close(self) -> None:
        """Finish the file: its end record, synced to disk."""
        if self._fd < 0:
            return
        self._pending += self._encoder.end()
        try:
            self.flush()
            try:
                os.fsync(self._fd)
            except OSError as error:
                raise self._error(error) from None
        finally:
            self._release()

    def discard(self) -> None:
        """Remove the file (nothing worth keeping was recorded)."""
        self._release()
        self.path.unlink(missing_ok=True)

    def _release(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def _error(self, error: OSError) -> FileError:
        """The error to raise; the file is given up (what it holds stays, truncated)."""
        if getattr(self, "_fd", -1) >= 0:
            self._release()
        return FileError(f"cannot write recording {self.path}: {error.strerror or error}")
