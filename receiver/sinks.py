"""Frame sinks: where rendered frames go (a window, a video file, PNGs, a raw pipe, nowhere).

One small surface for every sink, like aiortc's ``MediaRecorder`` / ``MediaBlackhole``::

    with open_sink("out.mp4", size=(640, 480), fps=30) as sink:
        for frame in frames:          # (H, W, 3) or (H, W, 4) uint8, rows top to bottom
            sink.write(frame)
    # leaving the block normally closes the sink (the file appears, whole, at this moment);
    # leaving it by an exception aborts it (nothing is left behind)

``open_sink(spec, size, fps)`` picks the sink from ``spec``:

==================  ==========================================================
``"window"``        a real window on the X display (``receiver.window.WindowSink``)
``"null"``          counts and checks frames, writes nothing
``"-"``             raw RGB24 frames on standard output, for
                    ``ffmpeg -f rawvideo -pix_fmt rgb24 -s WxH -r FPS -i - ...``
``*.mp4``           H.264 (libx264), yuv420p, through PyAV
``*.webm``          VP9 (libvpx-vp9), yuv420p, through PyAV
a folder            a PNG image sequence ``frame_000000.png``, ``frame_000001.png``, ...:
                    a path ending in ``/``, an existing folder, or a path with no suffix
==================  ==========================================================

Every sink that writes files writes them atomically: into a temporary sibling
(``.NAME.XXXX.tmp``) that is renamed onto the target at ``close()``, so a reader never
sees a half-written video and an interrupted render leaves the old output untouched.

A sink that cannot work fails in ``open_sink`` (not at the first frame) with a
``SinkError`` naming the path and the reason: a missing parent folder, an unwritable
place, a folder holding other files, an odd frame size for H.264, no display for the
window, a terminal on standard output for raw frames.

Frames are ``uint8`` arrays of shape ``(height, width, 3)`` (RGB) or ``(height, width, 4)``
(RGBA: the alpha channel is dropped, frames are meant to be opaque); a frame of another
size or type is a programming error (``ValueError``).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
import tempfile
from fractions import Fraction
from pathlib import Path
from types import TracebackType
from typing import IO, Any, ClassVar

import numpy as np
import numpy.typing as npt

from protocol import InkfaceError

from .images import encode_png

__all__ = [
    "FolderSink",
    "NullSink",
    "RawSink",
    "Sink",
    "SinkClosed",
    "SinkError",
    "VideoSink",
    "encode_png",
    "open_sink",
    "parse_size",
]

Frame = npt.NDArray[np.uint8]


class SinkError(InkfaceError):
    """A sink could not be opened or written (bad path, no display, broken pipe, ...)."""


class SinkClosed(SinkError):
    """The other end went away: the window was closed, or the reader of the pipe left.

    A renderer loop treats this as "stop", not as a failure.
    """


def parse_size(text: str) -> tuple[int, int]:
    """``"640x480"`` -> ``(640, 480)``; SinkError for anything else."""
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.isdigit() for p in parts):
        raise SinkError(f"size {text!r} is not WIDTHxHEIGHT: expected WxH, e.g. 640x480")
    width, height = int(parts[0]), int(parts[1])
    if not (16 <= width <= 8192 and 16 <= height <= 8192):
        raise SinkError(f"size {text!r} is out of range: each side must be 16..8192 pixels")
    return width, height


class Sink:
    """The common surface: ``write(frame)``, ``close()``, ``abort()``, context manager.

    ``size`` is ``(width, height)``, ``fps`` the nominal frame rate, ``frames_written``
    the number of frames accepted so far. ``realtime`` is True for sinks that show frames
    as they come (the window): an offline renderer paces itself to ``fps`` for them.
    """

    realtime: ClassVar[bool] = False
    description: str = "sink"

    def __init__(self, size: tuple[int, int], fps: float) -> None:
        width, height = int(size[0]), int(size[1])
        if width <= 0 or height <= 0:
            raise SinkError(f"frame size {width}x{height} is not positive")
        if not (fps > 0 and np.isfinite(fps)):
            raise SinkError(f"frame rate {fps!r} must be a positive number")
        self.size = (width, height)
        self.fps = float(fps)
        self.frames_written = 0
        self.closed = False

    # -- the surface -------------------------------------------------------------------
    def write(self, frame: npt.ArrayLike) -> None:
        """Take one frame; SinkClosed when the other end went away."""
        if self.closed:
            raise SinkError(f"{self.description}: write after close")
        rgb = self._rgb(frame)
        self._write(rgb)
        self.frames_written += 1

    def close(self) -> None:
        """Finish the output (flush encoders, rename temp files into place). Idempotent."""
        if self.closed:
            return
        self.closed = True
        self._close()

    def abort(self) -> None:
        """Stop and throw the partial output away (temp files removed). Idempotent."""
        if self.closed:
            return
        self.closed = True
        self._abort()

    def __enter__(self) -> Sink:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None or (exc_type is not None and issubclass(exc_type, SinkClosed)):
            self.close()
        else:
            self.abort()

    def __repr__(self) -> str:
        return (
            f"<{type(self).__name__} {self.description} {self.size[0]}x{self.size[1]}@{self.fps:g}>"
        )

    # -- for subclasses ----------------------------------------------------------------
    def _write(self, rgb: Frame) -> None:
        raise NotImplementedError

    def _close(self) -> None:
        pass

    def _abort(self) -> None:
        self._close()

    def _rgb(self, frame: npt.ArrayLike) -> Frame:
        array = np.asarray(frame)
        width, height = self.size
        if array.dtype != np.uint8 or array.ndim != 3 or array.shape[2] not in (3, 4):
            raise ValueError(
                f"{self.description}: a frame must be uint8 (H, W, 3|4), "
                f"got {array.dtype} {array.shape}"
            )
        if array.shape[:2] != (height, width):
            raise ValueError(
                f"{self.description}: frame is {array.shape[1]}x{array.shape[0]}, "
                f"the sink was opened for {width}x{height}"
            )
        if array.shape[2] == 4:
            array = array[:, :, :3]
        return np.ascontiguousarray(array)


class NullSink(Sink):
    """Checks and counts frames; keeps nothing."""

    description = "null"

    def _write(self, rgb: Frame) -> None:
        pass


class RawSink(Sink):
    """Raw RGB24 frames, row after row, on a binary stream (standard output by default)."""

    description = "raw RGB on standard output"

    def __init__(self, size: tuple[int, int], fps: float, stream: IO[bytes] | None = None) -> None:
        super().__init__(size, fps)
        if stream is None:
            if sys.stdout is None or sys.stdout.isatty():
                raise SinkError(
                    "refusing to write raw video frames to a terminal; pipe standard output "
                    "into a program (e.g. ffmpeg -f rawvideo -pix_fmt rgb24 "
                    f"-s {self.size[0]}x{self.size[1]} -r {self.fps:g} -i - out.mp4)"
                )
            sys.stdout.flush()
            stream = sys.stdout.buffer
        self._stream = stream

    def _write(self, rgb: Frame) -> None:
        try:
            self._stream.write(rgb.data.cast("B"))
        except BrokenPipeError as error:
            self.closed = True
            self._silence_stdout()
            raise SinkClosed("the reader of the raw frames went away (broken pipe)") from error

    def _close(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._silence_stdout()

    def _silence_stdout(self) -> None:
        # Python would report the broken pipe again when it flushes stdout at exit.
        if self._stream is getattr(sys.stdout, "buffer", None):
            try:
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, sys.stdout.fileno())
                os.close(devnull)
            except OSError:
                pass


def _check_parent(path: Path, what: str) -> Path:
    parent = path.parent if str(path.parent) else Path(".")
    if parent.exists() and not parent.is_dir():
        raise SinkError(f"cannot write {what} {path}: {parent} is not a folder")
    if not parent.is_dir():
        raise SinkError(f"cannot write {what} {path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise SinkError(f"cannot write {what} {path}: folder {parent} is not writable")
    return parent


class VideoSink(Sink):
    """A video file through PyAV: ``.mp4`` = H.264 (libx264), ``.webm`` = VP9; yuv420p.

    Written to a temporary sibling file and renamed onto ``path`` at ``close()``.
    ``options`` are passed to the encoder (defaults: x264 ``preset=veryfast crf=18``;
    VP9 realtime ``cpu-used=8 crf=30``), ``threads`` encoder threads (0 = FFmpeg decides).
    """

    CODECS: ClassVar[dict[str, tuple[str, str, dict[str, str]]]] = {
        ".mp4": ("mp4", "libx264", {"preset": "veryfast", "crf": "18"}),
        ".webm": (
            "webm",
            "libvpx-vp9",
            {"deadline": "realtime", "cpu-used": "8", "crf": "30", "b": "0"},
        ),
    }

    def __init__(
        self,
        path: str | os.PathLike[str],
        size: tuple[int, int],
        fps: float,
        options: dict[str, str] | None = None,
        threads: int = 0,
    ) -> None:
        super().__init__(size, fps)
        import av  # local: PyAV is heavy to import

        self.path = Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in self.CODECS:
            raise SinkError(
                f"cannot write video {self.path}: unknown suffix {suffix!r} (use .mp4 or .webm)"
            )
        container_format, codec, default_options = self.CODECS[suffix]
        self.description = f"{codec} video {self.path}"
        width, height = self.size
        if width % 2 or height % 2:
            raise SinkError(
                f"cannot write video {self.path}: {width}x{height} has an odd side; "
                "yuv420p video needs an even width and height"
            )
        if self.path.is_dir():
            raise SinkError(f"cannot write video {self.path}: it is a folder")
        parent = _check_parent(self.path, "video")
        rate = Fraction(self.fps).limit_denominator(1001)
        if rate <= 0:
            raise SinkError(f"cannot write video {self.path}: frame rate {self.fps:g} is too low")
        try:
            fd, temp_name = tempfile.mkstemp(
                prefix=f".{self.path.name}.", suffix=".tmp", dir=parent
            )
        except OSError as error:
            raise SinkError(f"cannot write video {self.path}: {error.strerror or error}") from None
        os.close(fd)
        self._temp = Path(temp_name)
        try:
            self._container: Any = av.open(str(self._temp), mode="w", format=container_format)
            stream: Any = self._container.add_stream(codec, rate=rate)
            stream.width = width
            stream.height = height
            stream.pix_fmt = "yuv420p"
            stream.codec_context.options = dict(default_options, **(options or {}))
            if threads:
                stream.codec_context.thread_count = threads
            self._stream = stream
        except (OSError, av.FFmpegError, ValueError) as error:
            self._temp.unlink(missing_ok=True)
            raise SinkError(f"cannot write video {self.path}: {error}") from error
        self._time_base = Fraction(1) / rate
        self._av = av

    def _write(self, rgb: Frame) -> None:
        frame = self._av.VideoFrame.from_ndarray(rgb, format="rgb24")
        frame.pts = self.frames_written
        frame.time_base = self._time_base
        try:
            for packet in self._stream.encode(frame):
                self._container.mux(packet)
        except (OSError, self._av.FFmpegError) as error:
            self.abort()
            raise SinkError(f"writing video {self.path} failed: {error}") from error

    def _close(self) -> None:
        try:
            for packet in self._stream.encode(None):
                self._container.mux(packet)
            self._container.close()
        except (OSError, self._av.FFmpegError) as error:
            self._temp.unlink(missing_ok=True)
            raise SinkError(f"writing video {self.path} failed: {error}") from error
        os.chmod(self._temp, 0o666 & ~_umask())
        os.replace(self._temp, self.path)

    def _abort(self) -> None:
        with contextlib.suppress(Exception):  # throwing the file away anyway
            self._container.close()
        self._temp.unlink(missing_ok=True)


FRAME_PATTERN = "frame_{:06d}.png"


class FolderSink(Sink):
    """A PNG image sequence ``frame_000000.png`` ... in a folder (RGB, 8 bits per channel).

    The frames go into a temporary sibling folder that replaces ``path`` at ``close()``.
    An existing ``path`` is replaced only if it holds nothing but ``frame_*.png`` files
    (a previous sequence); otherwise SinkError at open.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        size: tuple[int, int],
        fps: float,
        compress_level: int = 6,
    ) -> None:
        super().__init__(size, fps)
        self.path = Path(path)
        self.description = f"PNG sequence {self.path}"
        self.compress_level = compress_level
        if self.path.exists():
            if not self.path.is_dir():
                raise SinkError(
                    f"cannot write PNG sequence {self.path}: it is a file, not a folder"
                )
            others = [p.name for p in self.path.iterdir() if not _is_frame_name(p.name)]
            if others:
                raise SinkError(
                    f"cannot write PNG sequence {self.path}: the folder holds other files "
                    f"({', '.join(sorted(others)[:3])}{', ...' if len(others) > 3 else ''})"
                )
        parent = _check_parent(self.path, "PNG sequence")
        try:
            self._temp = Path(
                tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=parent)
            )
        except OSError as error:
            raise SinkError(
                f"cannot write PNG sequence {self.path}: {error.strerror or error}"
            ) from None

    def _write(self, rgb: Frame) -> None:
        data = encode_png(rgb, self.compress_level)
        (self._temp / FRAME_PATTERN.format(self.frames_written)).write_bytes(data)

    def _close(self) -> None:
        os.chmod(self._temp, 0o777 & ~_umask())
        old: Path | None = None
        if self.path.exists():
            old = Path(
                tempfile.mkdtemp(
                    prefix=f".{self.path.name}.", suffix=".old.tmp", dir=self._temp.parent
                )
            )
            os.replace(self.path, old / "seq")
        os.replace(self._temp, self.path)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)

    def _abort(self) -> None:
        shutil.rmtree(self._temp, ignore_errors=True)


def _is_frame_name(name: str) -> bool:
    return name.startswith("frame_") and name.endswith(".png") and name[6:-4].isdigit()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def open_sink(
    spec: str | os.PathLike[str], size: tuple[int, int], fps: float, **options: Any
) -> Sink:
    """The sink for ``spec`` (see the module docstring); SinkError if it cannot open.

    ``size`` is ``(width, height)`` of the frames that will be written. Keyword
    ``options`` go to the sink's constructor (e.g. ``title=`` for the window).
    """
    text = os.fspath(spec)
    if text == "window":
        from receiver.window import WindowSink

        return WindowSink(size, fps, **options)
    if text == "null":
        return NullSink(size, fps)
    if text == "-":
        return RawSink(size, fps, **options)
    if not text:
        raise SinkError("empty sink name; use window, null, -, FILE.mp4, FILE.webm or a folder")
    path = Path(text)
    suffix = path.suffix.lower()
    if suffix in VideoSink.CODECS and not text.endswith(("/", os.sep)):
        return VideoSink(path, size, fps, **options)
    if text.endswith(("/", os.sep)) or path.is_dir() or not suffix:
        return FolderSink(path, size, fps, **options)
    raise SinkError(
        f"unknown sink {text!r}: use window, null, - (raw RGB on stdout), FILE.mp4, FILE.webm "
        "or a folder for PNG frames"
    )
