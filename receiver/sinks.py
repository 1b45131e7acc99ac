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
                    (``pixel_format="rgba"``: RGBA, ``-pix_fmt rgba``)
``*.mp4``           H.264 (libx264), yuv420p, through PyAV
``*.webm``          VP9 (libvpx-vp9), yuv420p; with ``alpha``: yuva420p, the track
                    flagged ``AlphaMode 1`` (what browsers, OBS and editors read)
``*.mov``           ProRes 4444 (prores_ks), yuv444p10le; with ``alpha``: yuva444p10le
``"virtualcam"``    a virtual camera through pyvirtualcam (``"virtualcam:DEVICE"``
                    names one), ``receiver.virtualcam.VirtualCameraSink``
a folder            a PNG image sequence ``frame_000000.png``, ``frame_000001.png``, ...:
                    a path ending in ``/``, an existing folder, or a path with no suffix
                    (RGB; with ``alpha``: RGBA, PNG colour type 6)
==================  ==========================================================

``open_sink(..., alpha=True)`` asks for the frames' alpha to be kept (a render over a
see-through background, ``see_through``): a .webm, a .mov, a PNG folder, ``-`` with
``pixel_format="rgba"``, ``null`` and the window (which shows the see-through parts
black: a view, not an output) take it; an .mp4, raw RGB and the virtual camera have
no alpha channel and refuse it in ``open_sink`` with one line naming what does
(``check_alpha``). Alpha is straight (not premultiplied), as the renderer gives it.

``sink.hold()`` repeats the last frame for one more slot of the rate, as cheaply as the
format allows (a video file lengthens the frame's duration; nothing is encoded): a live
receiver behind ``receiver.clocked_sink.ClockedSink`` keeps real time this way.

Every sink that writes files writes them atomically: into a partial sibling
``.NAME.inkface-partial-PID-XXXXXXXX.tmp`` (PID: the writing process; locked while it
writes) that is renamed onto the target at ``close()``, so a reader never sees a
half-written video and an interrupted render leaves the old output untouched. ``abort()``
(an exception, Ctrl-C, SIGTERM in ``inkface render``) removes it; what a SIGKILL leaves is
removed by the next sink opened on the same target (``protocol.remove_stale_partials``).

A video file or PNG sequence that runs out of room (a full disk, a quota, the file size
limit) is not lost: the sink closes it with the frames it has, under the target's name,
and raises ``SinkFull`` (a ``SinkError``) saying so, e.g. ``No space left on device
writing video out.mp4: it was closed with its first 812 frames (27.1 s), playable``.
Every error names the target, never the partial file.

A sink that cannot work fails in ``open_sink`` (not at the first frame) with a
``SinkError`` naming the path and the reason: a missing parent folder, an unwritable
place, a folder holding other files, an odd frame size for H.264, no display for the
window, a terminal on standard output for raw frames.

Frames are ``uint8`` arrays of shape ``(height, width, 3)`` (RGB) or ``(height, width, 4)``
(RGBA: an opaque sink drops the alpha channel, an alpha sink keeps it and gives an RGB
frame alpha 255); a frame of another size or type is a programming error (``ValueError``).
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import sys
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from types import TracebackType
from typing import IO, Any, ClassVar

import numpy as np
import numpy.typing as npt

from inkface.protocol import (
    FULL_ERRNOS,
    GuardedFile,
    InkfaceError,
    PartialOutput,
    SpaceReserve,
    remove_stale_partials,
)
from inkface.receiver.images import encode_png

__all__ = [
    "FolderSink",
    "NullSink",
    "RawSink",
    "Sink",
    "SinkClosed",
    "SinkError",
    "SinkFull",
    "Soundtrack",
    "VideoSink",
    "check_alpha",
    "encode_png",
    "is_virtualcam",
    "open_sink",
    "parse_size",
    "see_through",
]

Frame = npt.NDArray[np.uint8]


class SinkError(InkfaceError):
    """A sink could not be opened or written (bad path, no display, broken pipe, ...)."""


class SinkFull(SinkError):
    """The disk (or the file size limit) ran out: the output was closed with what it had.

    ``path`` is the output, now a whole (playable) file of its first ``frames`` frames;
    None when nothing could be kept.
    """

    def __init__(self, message: str, path: Path | None = None, frames: int = 0) -> None:
        super().__init__(message)
        self.path = path
        self.frames = frames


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
    alpha: bool = False
    """Whether the frames' alpha is kept: ``_write`` gets (H, W, 4) RGBA, else (H, W, 3)."""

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

    def hold(self) -> None:
        """Show the last frame for one more slot of the rate (a repeat), as cheaply as the
        format allows: a video file lengthens that frame (no encoding), a PNG folder
        writes the same file again, a raw pipe the same bytes. Nothing before a frame."""
        if self.closed:
            raise SinkError(f"{self.description}: hold after close")
        if self.frames_written == 0:
            return
        self._hold()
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

    def _hold(self) -> None:
        pass  # a sink that keeps nothing has nothing to repeat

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
        if array.shape[2] == 4 and not self.alpha:
            array = array[:, :, :3]
        elif array.shape[2] == 3 and self.alpha:
            opaque = np.full((height, width, 1), 255, np.uint8)
            array = np.concatenate([array, opaque], axis=2)
        return np.ascontiguousarray(array)


class NullSink(Sink):
    """Checks and counts frames; keeps nothing."""

    description = "null"

    def _write(self, rgb: Frame) -> None:
        pass


class RawSink(Sink):
    """Raw frames, row after row, on a binary stream (standard output by default):
    ``pixel_format`` "rgb" (rgb24, 3 bytes a pixel) or "rgba" (4, straight alpha)."""

    PIXEL_FORMATS: ClassVar[dict[str, str]] = {"rgb": "rgb24", "rgba": "rgba"}
    """Our name -> FFmpeg's ``-pix_fmt`` for the same bytes."""

    def __init__(
        self,
        size: tuple[int, int],
        fps: float,
        stream: IO[bytes] | None = None,
        pixel_format: str = "rgb",
    ) -> None:
        super().__init__(size, fps)
        if pixel_format not in self.PIXEL_FORMATS:
            raise SinkError(f"raw pixel format {pixel_format!r} is not rgb or rgba")
        self.alpha = pixel_format == "rgba"
        self.pixel_format = pixel_format
        self.description = f"raw {pixel_format.upper()} on standard output"
        if stream is None:
            if sys.stdout is None or sys.stdout.isatty():
                raise SinkError(
                    "refusing to write raw video frames to a terminal; pipe standard output "
                    f"into a program (e.g. ffmpeg -f rawvideo -pix_fmt {self.ffmpeg_format} "
                    f"-s {self.size[0]}x{self.size[1]} -r {self.fps:g} -i - out.mp4)"
                )
            sys.stdout.flush()
            stream = sys.stdout.buffer
        self._stream = stream

    @property
    def ffmpeg_format(self) -> str:
        """What ``ffmpeg -f rawvideo -pix_fmt`` calls these bytes."""
        return self.PIXEL_FORMATS[self.pixel_format]

    def _write(self, rgb: Frame) -> None:
        self._last = rgb
        self._send(rgb)

    def _hold(self) -> None:
        self._send(self._last)

    def _send(self, rgb: Frame) -> None:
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


@dataclass(frozen=True, slots=True, eq=False)
class Soundtrack:
    """Audio for a ``VideoSink`` (``audio=``): AAC in .mp4, Opus in .webm, from time 0."""

    samples: npt.NDArray[np.float32]
    """(N,) mono float32 in -1..1."""
    sample_rate: int
    """Samples per second."""


class _AudioTrack:
    """A soundtrack's stream in an open container, encoded in step with the video (so
    the muxer can interleave): ``until(seconds)`` gives the packets up to there."""

    CODECS: ClassVar[dict[str, tuple[str, int]]] = {
        ".mp4": ("aac", 0),
        ".mov": ("aac", 0),
        ".webm": ("libopus", 48000),
    }

    def __init__(self, av: Any, container: Any, suffix: str, track: Soundtrack) -> None:
        codec, rate = self.CODECS[suffix]
        rate = rate or int(track.sample_rate)
        self._stream: Any = container.add_stream(codec, rate=rate)
        self._stream.layout = "mono"
        self._resampler = av.AudioResampler(
            format=self._stream.format.name, layout="mono", rate=rate
        )
        self._av = av
        self._track = track
        self._sent = 0

    def until(self, seconds: float | None) -> list[Any]:
        """Encoded packets of the samples up to ``seconds`` (None: all, and flush)."""
        total = len(self._track.samples)
        end = total if seconds is None else min(total, int(seconds * self._track.sample_rate))
        packets: list[Any] = []
        if end > self._sent:
            piece = np.ascontiguousarray(self._track.samples[self._sent : end], dtype=np.float32)
            frame = self._av.AudioFrame.from_ndarray(
                piece.reshape(1, -1), format="flt", layout="mono"
            )
            frame.sample_rate = int(self._track.sample_rate)
            frame.pts = self._sent
            frame.time_base = Fraction(1, int(self._track.sample_rate))
            self._sent = end
            for out in self._resampler.resample(frame):
                packets += self._stream.encode(out)
        if seconds is None:
            for out in self._resampler.resample(None):
                packets += self._stream.encode(out)
            packets += self._stream.encode(None)
        return packets


class VideoSink(Sink):
    """A video file through PyAV: ``.mp4`` = H.264 (libx264), ``.webm`` = VP9; yuv420p;
    ``.mov`` = ProRes 4444 (prores_ks), yuv444p10le.

    ``alpha=True`` keeps the frames' alpha: a .webm is VP9 yuva420p (libvpx writes the
    alpha as a second stream in Matroska's BlockAdditional and the muxer flags the track
    ``AlphaMode 1`` from the pixel format), a .mov ProRes 4444 yuva444p10le; an .mp4
    refuses it (SinkError: H.264 has no alpha).

    Written to a partial sibling (``protocol.PartialOutput``) renamed onto ``path`` at
    ``close()``. ``options`` are passed to the encoder (defaults: x264 ``preset=veryfast
    crf=18``; VP9 realtime ``cpu-used=8 crf=30``), ``threads`` encoder threads (0 = FFmpeg
    decides). On a full disk (or at the file size limit) the video is finished with the
    frames muxed so far, in room kept back for it, and renamed onto ``path``; ``SinkFull``
    then says how many frames it kept.
    """

    CODECS: ClassVar[dict[str, tuple[str, str, dict[str, str]]]] = {
        ".mp4": ("mp4", "libx264", {"preset": "veryfast", "crf": "18"}),
        ".webm": (
            "webm",
            "libvpx-vp9",
            {"deadline": "realtime", "cpu-used": "8", "crf": "30", "b": "0"},
        ),
        # ProRes 4444 (with alpha when the pixels have it); vendor apl0 is what Final
        # Cut and Apple's decoders expect of a ProRes file
        ".mov": ("mov", "prores_ks", {"profile": "4444", "vendor": "apl0"}),
    }
    PIXEL_FORMATS: ClassVar[dict[str, tuple[str, str | None]]] = {
        ".mp4": ("yuv420p", None),
        ".webm": ("yuv420p", "yuva420p"),
        ".mov": ("yuv444p10le", "yuva444p10le"),
    }
    """suffix -> (opaque pixel format, pixel format with alpha or None: none)."""
    LIVE_OPTIONS: ClassVar[dict[str, dict[str, str]]] = {".mp4": {"bf": "0"}}
    """``live=True`` (a live receiver's file, with repeats as held frames): frames in
    display order, so each frame's length, a hold included, reaches the container."""
    MUXER_OPTIONS: ClassVar[dict[str, dict[str, str]]] = {
        ".webm": {"cluster_size_limit": str(256 * 1024), "cluster_time_limit": "2000"},
    }
    """A WebM cluster is held in memory until it is complete: these bound what a full
    disk can find still unwritten (and so the room kept back for it)."""
    ROOM_BASE: ClassVar[int] = 256 * 1024
    """Bytes kept back to finish a video (the muxer's buffer, its index, the trailer) ..."""
    ROOM_PER_FRAME: ClassVar[int] = 32
    """... plus this many per frame muxed (an mp4 index entry is about 12 to 20 bytes),
    plus what was muxed but not yet written (a WebM cluster)."""

    def __init__(
        self,
        path: str | os.PathLike[str],
        size: tuple[int, int],
        fps: float,
        options: dict[str, str] | None = None,
        threads: int = 0,
        live: bool = False,
        audio: Soundtrack | None = None,
        alpha: bool = False,
    ) -> None:
        super().__init__(size, fps)
        import av  # local: PyAV is heavy to import

        self._soundtrack = audio
        self._audio: _AudioTrack | None = None
        self.path = Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in self.CODECS:
            raise SinkError(
                f"cannot write video {self.path}: unknown suffix {suffix!r} "
                "(use .mp4, .webm or .mov)"
            )
        if alpha:
            check_alpha(self.path)
        self.alpha = alpha
        opaque, see_through_format = self.PIXEL_FORMATS[suffix]
        self._pix_fmt = see_through_format if alpha and see_through_format else opaque
        self._format = self.CODECS[suffix]
        if live and suffix in self.LIVE_OPTIONS:
            options = dict(self.LIVE_OPTIONS[suffix], **(options or {}))
        self.description = f"{self._format[1]} video {self.path}"
        width, height = self.size
        if width % 2 or height % 2:
            raise SinkError(
                f"cannot write video {self.path}: {width}x{height} has an odd side; "
                f"{self._pix_fmt} video needs an even width and height"
            )
        if self.path.is_dir():
            raise SinkError(f"cannot write video {self.path}: it is a folder")
        _check_parent(self.path, "video")
        rate = Fraction(self.fps).limit_denominator(1001)
        if rate <= 0:
            raise SinkError(f"cannot write video {self.path}: frame rate {self.fps:g} is too low")
        self._time_base = Fraction(1) / rate
        self._av = av
        self.muxed = 0
        """Frames (packets) in the file so far."""
        self.muxed_until = 0.0
        """Seconds of video in the file so far (the end of its latest frame)."""
        self._last_frame: Any = None
        self._held = False
        self._packet_bytes = 0
        remove_stale_partials(self.path)
        try:
            self._partial = PartialOutput(self.path)
        except OSError as error:
            raise SinkError(f"cannot write video {self.path}: {error.strerror or error}") from None
        self._reserve: SpaceReserve | None = None
        try:
            self._open(rate, options or {}, threads)
        except BaseException as error:
            self._discard()
            if isinstance(error, OSError | av.FFmpegError | ValueError):
                raise SinkError(f"cannot write video {self.path}: {_reason(error)}") from error
            raise

    def _open(self, rate: Fraction, options: dict[str, str], threads: int) -> None:
        container_format, codec, default_options = self._format
        self._reserve = SpaceReserve(self.path)
        if not self._reserve.ensure(self.ROOM_BASE):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self._file = GuardedFile(self._partial.fd, self._reserve)
        self._container: Any = self._av.open(
            self._file,
            mode="w",
            format=container_format,
            options=self.MUXER_OPTIONS.get(self.path.suffix.lower(), {}),
        )
        stream: Any = self._container.add_stream(codec, rate=rate)
        stream.width, stream.height = self.size
        stream.pix_fmt = self._pix_fmt
        stream.codec_context.options = dict(default_options, **options)
        if threads:
            stream.codec_context.thread_count = threads
        self._stream = stream
        if self._soundtrack is not None:
            suffix = self.path.suffix.lower()
            self._audio = _AudioTrack(self._av, self._container, suffix, self._soundtrack)

    def _write(self, rgb: Frame) -> None:
        frame = self._av.VideoFrame.from_ndarray(rgb, format="rgba" if self.alpha else "rgb24")
        self._last_frame, self._held = frame, False
        try:
            self._encode(frame, self.frames_written)
        except (OSError, self._av.FFmpegError) as error:
            raise self._failed(error) from error
        if self._file.full is not None:
            self.closed = True
            self._finish()

    def _hold(self) -> None:
        self._held = True  # the next frame's pts says how long this one lasts

    def _encode(self, frame: Any, slot: int) -> None:
        frame.pts = slot
        frame.time_base = self._time_base
        self._mux(self._stream.encode(frame))
        if self._audio is not None:
            self._mux_audio(self._audio.until((slot + 1) / self.fps))

    def _mux_audio(self, packets: list[Any]) -> None:
        """Mux soundtrack packets (not counted as frames) while there is room."""
        for packet in packets:
            if self._file.full is None:
                self._packet_bytes += packet.size
                self._container.mux(packet)

    def _mux(self, packets: Any) -> None:
        """Mux ``packets`` while there is room; keep the reserve ahead of the index."""
        assert self._reserve is not None
        for packet in packets:
            if self._file.full is not None:
                return  # the encoder's later frames are dropped: the room is for the trailer
            if packet.pts is not None:
                end = float(packet.pts * packet.time_base) + 1.0 / self.fps
                self.muxed_until = max(self.muxed_until, end)
            self._packet_bytes += packet.size
            self._container.mux(packet)
            self.muxed += 1
            unwritten = max(0, self._packet_bytes - self._file.written)
            room = self.ROOM_BASE + self.ROOM_PER_FRAME * self.muxed + unwritten
            if not self._reserve.ensure(room):
                self._file.mark_full(OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)))

    def _close(self) -> None:
        try:
            if self._held and self._file.full is None:
                # the last slot shows the last frame again, so the file lasts to its end
                self._encode(self._last_frame, self.frames_written - 1)
            self._mux(self._stream.encode(None))
            if self._audio is not None:
                self._mux_audio(self._audio.until(None))
        except (OSError, self._av.FFmpegError) as error:
            raise self._failed(error) from error
        self._finish()

    def _failed(self, error: BaseException) -> SinkError:
        """Throw the file away; the error to raise, naming the output."""
        self.closed = True
        self._abort()
        return SinkError(f"writing video {self.path} failed: {_reason(error)}")

    def _finish(self) -> None:
        """Trailer, rename into place; SinkFull if the room ran out on the way."""
        try:
            self._container.close()
        except (OSError, self._av.FFmpegError) as error:
            self._discard()
            raise SinkError(f"writing video {self.path} failed: {_reason(error)}") from error
        full = self._file.full
        if full is not None and self.muxed == 0:
            self._discard()
            raise SinkFull(f"{_reason(full)} writing video {self.path}: no frame could be kept")
        try:
            os.chmod(self._partial.path, 0o666 & ~_umask())
            os.replace(self._partial.path, self.path)
        except OSError as error:
            self._discard()
            raise SinkError(f"writing video {self.path} failed: {_reason(error)}") from None
        self._partial.release()
        if self._reserve is not None:
            self._reserve.release()
        if full is not None:
            raise SinkFull(
                f"{_reason(full)} writing video {self.path}: it was closed with its first "
                f"{self.muxed_until:.1f} s ({self.muxed} frames), playable",
                path=self.path,
                frames=self.muxed,
            )

    def _abort(self) -> None:
        with contextlib.suppress(Exception):  # throwing the file away anyway
            self._container.close()
        self._discard()

    def _discard(self) -> None:
        if self._reserve is not None:
            self._reserve.release()
        self._partial.remove()


def _reason(error: BaseException) -> str:
    """An error's reason without file names (which would be the partial file's)."""
    if isinstance(error, OSError) and error.strerror:
        return error.strerror
    return str(error)


FRAME_PATTERN = "frame_{:06d}.png"


class FolderSink(Sink):
    """A PNG image sequence ``frame_000000.png`` ... in a folder (RGB, 8 bits per channel;
    ``alpha=True``: RGBA, colour type 6, straight alpha).

    The frames go into a partial sibling folder (``receiver._partial``) that replaces
    ``path`` at ``close()``. An existing ``path`` is replaced only if it holds nothing but
    ``frame_*.png`` files (a previous sequence); otherwise SinkError at open. On a full
    disk the whole frames so far replace ``path`` and ``SinkFull`` says how many.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        size: tuple[int, int],
        fps: float,
        compress_level: int = 6,
        alpha: bool = False,
    ) -> None:
        super().__init__(size, fps)
        self.path = Path(path)
        self.description = f"PNG sequence {self.path}"
        self.compress_level = compress_level
        self.alpha = alpha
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
        _check_parent(self.path, "PNG sequence")
        remove_stale_partials(self.path)
        try:
            self._partial = PartialOutput(self.path, folder=True)
        except OSError as error:
            raise SinkError(
                f"cannot write PNG sequence {self.path}: {error.strerror or error}"
            ) from None
        self._temp = self._partial.path

    def _write(self, rgb: Frame) -> None:
        self._last_png = encode_png(rgb, self.compress_level)
        self._store(self._last_png)

    def _hold(self) -> None:
        self._store(self._last_png)

    def _store(self, data: bytes) -> None:
        name = self._temp / FRAME_PATTERN.format(self.frames_written)
        try:
            name.write_bytes(data)
        except OSError as error:
            name.unlink(missing_ok=True)
            if error.errno not in FULL_ERRNOS:
                self.abort()
                raise SinkError(
                    f"writing PNG sequence {self.path} failed: {_reason(error)}"
                ) from None
            self._salvage(error)

    def _salvage(self, error: OSError) -> None:
        """The whole frames so far become the sequence; SinkFull says so."""
        self.closed = True
        if self.frames_written == 0:
            self._partial.remove()
            raise SinkFull(f"{_reason(error)} writing PNG sequence {self.path}: no frame kept")
        self._close()
        raise SinkFull(
            f"{_reason(error)} writing PNG sequence {self.path}: it holds the first "
            f"{self.frames_written} frames",
            path=self.path,
            frames=self.frames_written,
        )

    def _close(self) -> None:
        try:
            self._replace()
        except OSError as error:
            self._partial.remove()
            raise SinkError(f"writing PNG sequence {self.path} failed: {_reason(error)}") from None
        self._partial.release()

    def _replace(self) -> None:
        os.chmod(self._temp, 0o777 & ~_umask())
        old: Path | None = None
        if self.path.exists():
            old = self._temp.parent / (self._temp.name.removesuffix(".tmp") + ".old.tmp")
            os.mkdir(old)
            os.replace(self.path, old / "seq")
        os.replace(self._temp, self.path)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)

    def _abort(self) -> None:
        self._partial.remove()


def _is_frame_name(name: str) -> bool:
    return name.startswith("frame_") and name.endswith(".png") and name[6:-4].isdigit()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def see_through(background: Any) -> bool:
    """Whether frames rendered over ``background`` (a colour tuple with 3 or 4 values, or
    an (h, w, 3|4) image, as ``receiver.gl.Renderer`` takes) can have alpha under 255:
    then the sink should be opened with ``alpha=True``."""
    if isinstance(background, np.ndarray):
        return (
            background.ndim == 3
            and background.shape[2] == 4
            and bool((background[..., 3] < 255).any())
        )
    values = tuple(background)
    return len(values) == 4 and int(values[3]) < 255


VIRTUALCAM = "virtualcam"
"""The virtual camera's sink name: ``virtualcam`` or ``virtualcam:DEVICE``."""

_ALPHA_FORMATS = ".webm (VP9 with alpha), .mov (ProRes 4444) or FOLDER/ (RGBA PNGs)"


def is_virtualcam(spec: str | os.PathLike[str]) -> bool:
    """Whether ``spec`` names the virtual camera (``virtualcam[:DEVICE]``)."""
    text = os.fspath(spec)
    return text == VIRTUALCAM or text.startswith(VIRTUALCAM + ":")


def check_alpha(spec: str | os.PathLike[str], pixel_format: str = "rgb") -> None:
    """SinkError, naming the sinks that can, when ``spec`` cannot keep alpha: an .mp4,
    raw RGB (``-`` without ``pixel_format="rgba"``), the virtual camera."""
    text = os.fspath(spec)
    why = ""
    if text == "-" and pixel_format != "rgba":
        why = "raw RGB has no alpha: add --pixel-format rgba for raw RGBA, or write"
    elif is_virtualcam(text):
        why = "a virtual camera has no alpha channel (use a chroma-key colour), or write"
    elif Path(text).suffix.lower() == ".mp4" and not text.endswith(("/", os.sep)):
        why = f"{text}: H.264 in .mp4 has no alpha channel; write"
    if why:
        raise SinkError(
            f"a transparent background needs an output with alpha: {why} {_ALPHA_FORMATS}"
        )


def open_sink(
    spec: str | os.PathLike[str],
    size: tuple[int, int],
    fps: float,
    *,
    alpha: bool = False,
    **options: Any,
) -> Sink:
    """The sink for ``spec`` (see the module docstring); SinkError if it cannot open.

    ``size`` is ``(width, height)`` of the frames that will be written. ``alpha``: keep
    the frames' alpha (SinkError from ``check_alpha`` where the format has none).
    ``pixel_format`` ("rgb" or "rgba") is for ``-`` only. Keyword ``options`` go to the
    sink's constructor (e.g. ``title=`` for the window).
    """
    text = os.fspath(spec)
    pixel_format = str(options.pop("pixel_format", "rgb"))
    if alpha:
        check_alpha(text, pixel_format)
    if text == "-":
        return RawSink(size, fps, pixel_format=pixel_format, **options)
    if pixel_format != "rgb":
        raise SinkError(
            f"pixel format {pixel_format} is for raw frames on standard output (-), "
            f"not for {text or 'an empty sink name'}"
        )
    if text == "window":
        from inkface.receiver.window import WindowSink

        return WindowSink(size, fps, **options)
    if text == "null":
        return NullSink(size, fps)
    if is_virtualcam(text):
        from inkface.receiver.virtualcam import VirtualCameraSink

        device = text.partition(":")[2] or None
        return VirtualCameraSink(size, fps, device=device, **options)
    if not text:
        raise SinkError(
            "empty sink name; use window, null, -, virtualcam, FILE.mp4, FILE.webm, FILE.mov "
            "or a folder"
        )
    path = Path(text)
    suffix = path.suffix.lower()
    if suffix in VideoSink.CODECS and not text.endswith(("/", os.sep)):
        return VideoSink(path, size, fps, alpha=alpha, **options)
    if text.endswith(("/", os.sep)) or path.is_dir() or not suffix:
        return FolderSink(path, size, fps, alpha=alpha, **options)
    raise SinkError(
        f"unknown sink {text!r}: use window, null, - (raw RGB on stdout), virtualcam, "
        "FILE.mp4, FILE.webm, FILE.mov or a folder for PNG frames"
    )
