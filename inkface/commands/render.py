"""``inkface render REC.ifp --artset NAME -o OUT``: a recording rendered offline to any sink.

This file knows how to turn a recorded parameter stream into frames at a chosen rate
and hand them to a sink; the drawing is ``receiver.gl.Renderer``, the output
``receiver.sinks.open_sink`` (window, null, ``-``, ``.mp4``, ``.webm``, a PNG folder).

Timing: output frame k shows the recording at t = k / fps (``--fps``, default the
recording's rate), holding the latest recorded frame at or before t (its ``times``, or
i / rate); the output lasts as long as the recording (``--frames N`` stops after N).
A window is paced to real time; files are written as fast as the renderer goes.

Everything that can fail from outside (unreadable recording, unknown art set, a sink
that can't open, a bad training profile) fails before the first frame with one line.
Output files appear whole at the end, or not at all: Ctrl-C or SIGTERM removes the
partial file and leaves the old output in place (exit 130); what a SIGKILL leaves
(``.OUT.inkface-partial-PID-XXXXXXXX.tmp``) the next render of OUT removes; a full disk
closes the video with the frames so far and says so (``receiver.sinks.SinkFull``). An
output that is one of the inputs (the recording, the training profile, the background
image, the art set's folder) is refused before anything is read; a video given as the
recording is named as one, with the ``inkface track`` command that makes a recording of
it. A render ends with one line on standard error: frames, seconds, size and where.

Per-user training (issue 9): ``--training PROFILE`` applies the profile to the art set
(``receiver.training.apply_training``) before rendering, as ``inkface receive`` does.

Transparency (issue 17): ``--background transparent`` (or a colour with alpha under 255)
renders straight RGBA whose alpha is the face's feathered mask, into an output that keeps
it: FOLDER/ (RGBA PNGs), .webm (VP9 with alpha), .mov (ProRes 4444), ``-`` with
``--pixel-format rgba``; an .mp4 (or raw RGB, or the virtual camera) is refused before
anything is rendered (docs/output.md).
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import shlex
import stat
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any, cast

import numpy as np
import numpy.typing as npt

from inkface import _options
from inkface._options import (
    add_artset,
    add_background,
    add_expressive,
    add_follow_head,
    add_frames,
    add_pixel_format,
    add_training,
)
from inkface._signals import defer_signals_in, interrupt_on_signals, raise_if_interrupted
from inkface.protocol import MAX_FPS, MIN_FPS, InkfaceError, Recording, check_not_input
from inkface.receiver.artset import ArtSet
from inkface.receiver.sinks import (
    Sink,
    SinkClosed,
    is_virtualcam,
    open_sink,
    parse_size,
    see_through,
)

logger = logging.getLogger(__name__)

__all__ = [
    "configure",
    "frame_schedule",
    "read_any_recording",
    "render_recording",
    "run",
]


class RenderError(InkfaceError):
    """A render that cannot start: bad flags, unreadable input."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "recording", metavar="REC", help="recorded parameters: an .ifp file (or a .fap file)"
    )
    add_artset(parser, required=True, help="installed art set name, or a folder")
    parser.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="OUT",
        help="FILE.mp4 (H.264), FILE.webm (VP9), FILE.mov (ProRes 4444), FOLDER/ (PNG "
        "frames), - (raw frames on stdout), window, virtualcam[:DEVICE], null",
    )
    parser.add_argument(
        "--size", default="640x480", metavar="WxH", help="output size (default 640x480)"
    )
    parser.add_argument(
        "--fps",
        type=float,
        default=None,
        metavar="N",
        help="output frame rate (default: the recording's)",
    )
    add_frames(parser, what="output frames")
    add_background(parser)
    add_follow_head(parser)
    add_expressive(parser)
    add_pixel_format(parser)
    add_training(
        parser,
        help="a user's training profile (inkface train) replacing the art set's default "
        "training points",
    )


def parse_background(text: str) -> tuple[int, ...] | npt.NDArray[np.uint8]:
    """``#rrggbb[aa]``, ``r,g,b[,a]``, ``transparent`` or a PNG path -> a colour tuple or
    an RGBA image (``inkface._options.parse_background``); RenderError otherwise."""
    try:
        return _options.parse_background(text)
    except _options.BackgroundError as error:
        raise RenderError(str(error)) from None


def read_any_recording(path: str | os.PathLike[str]) -> Recording:
    """An ``.ifp`` recording, or a ``.fap`` file converted (``protocol.read_any_recording``)."""
    from inkface.protocol import read_any_recording as read_either

    target = Path(path)  # a missing file or a folder: protocol.FileError from the reader
    recording = read_either(target)
    if recording.truncated:
        logger.warning("%s is truncated; rendering its %d whole frames", target, len(recording))
    return recording


def frame_schedule(
    recording: Recording, fps: float, limit: int | None = None
) -> npt.NDArray[np.int64]:
    """For each output frame, the index of the recorded frame it shows (sample and hold).

    Output frame k is at t = k / fps; it shows the latest recorded frame whose time is
    <= t. The output spans the recording: its last frame's time plus one recorded frame.
    """
    count = len(recording)
    if count == 0:
        return np.zeros(0, dtype=np.int64)
    times = recording.frame_times()
    duration = float(times[-1]) + 1.0 / recording.fps
    total = max(1, int(math.floor(duration * fps + 1e-6)))
    if limit is not None:
        total = min(total, limit)
    ticks = np.arange(total, dtype=np.float64) / fps
    indices = np.searchsorted(times, ticks + 1e-9, side="right") - 1
    return np.clip(indices, 0, count - 1).astype(np.int64)


def render_recording(
    recording: Recording,
    artset: ArtSet,
    sink: Sink,
    *,
    fps: float | None = None,
    frames: int | None = None,
    background: tuple[int, ...] | npt.NDArray[np.uint8] = (255, 255, 255, 255),
    progress: Callable[[int, int], None] | None = None,
    ctx: Any | None = None,
    follow_head: str = "on",
    expressive: bool = False,
) -> int:
    """Render ``recording`` into ``sink`` (already open, sized for the output); frames written.

    fps: output rate (default the sink's). ctx: a moderngl context to use (default: a new one,
    released at the end). Stops early, without error, when the sink's other end goes away
    (``SinkClosed``: the window was closed, the pipe's reader left). The caller closes the
    sink.
    """
    from inkface.receiver import gl

    rate = float(fps or sink.fps)
    schedule = frame_schedule(recording, rate, frames)
    params = recording.parameters()
    own_context = ctx is None
    context: Any = gl.create_context() if own_context else ctx
    width, height = sink.size
    renderer = gl.Renderer(
        context,
        artset,
        size=(width, height),
        background=cast(gl.Background, background),
        follow_head=cast(Any, follow_head),
        expressive=expressive,
    )
    frame = np.empty((height, width, 4), dtype=np.uint8)
    written = 0
    start = time.monotonic()
    try:
        for k, index in enumerate(schedule):
            raise_if_interrupted()  # a SIGTERM the encoder's file callback swallowed
            renderer.render(params[index], k, out=frame)
            if sink.realtime:
                delay = start + k / rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            try:
                sink.write(frame)
            except SinkClosed as error:
                logger.warning("stopped after %d frames: %s", written, error)
                break
            written += 1
            if progress is not None:
                progress(written, len(schedule))
    finally:
        renderer.release()
        if own_context:
            context.release()
    return written


class _ProgressBar:
    """``rendering  120/300 [=========>          ]  40%  85 fps`` on a terminal."""

    def __init__(self, stream: IO[str], label: str) -> None:
        self.stream = stream
        self.label = label
        self.start = time.monotonic()
        self.last = 0.0

    def __call__(self, done: int, total: int) -> None:
        now = time.monotonic()
        if done < total and now - self.last < 0.1:
            return
        self.last = now
        width = 30
        filled = int(width * done / max(total, 1))
        bar = "=" * filled + (">" if filled < width else "") + " " * max(0, width - filled - 1)
        rate = done / max(now - self.start, 1e-9)
        percent = 100 * done // max(total, 1)
        self.stream.write(f"\r{self.label} {done:>6}/{total} [{bar}] {percent:3d}% {rate:5.0f} fps")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()

    def finish(self) -> None:
        self.stream.write("\n")
        self.stream.flush()


_NOT_FILES = ("-", "window", "null")  # sinks that are not a path (and virtualcam[:DEVICE])


def _check_flags(args: argparse.Namespace) -> None:
    if args.fps is not None and not (math.isfinite(args.fps) and MIN_FPS <= args.fps <= MAX_FPS):
        raise RenderError(f"--fps {args.fps:g} must be in {MIN_FPS:g}..{MAX_FPS:g}")
    if args.output not in _NOT_FILES and not is_virtualcam(args.output):
        inputs = (args.recording, args.training, args.background, args.artset)
        check_not_input(args.output, inputs, "render output")


def run(args: argparse.Namespace) -> int:
    with interrupt_on_signals():  # SIGTERM as Ctrl-C: the sink aborts, its partial file goes
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    from inkface.receiver.artset import load_artset

    size = parse_size(args.size)
    _check_flags(args)
    background = parse_background(args.background)
    try:
        recording = read_any_recording(args.recording)
    except InkfaceError:
        _check_not_video(args.recording)  # a clearer error than "not an .ifp recording"
        raise
    if len(recording) == 0:
        raise RenderError(f"recording {args.recording} holds no frames")
    artset = load_artset(args.artset)
    if args.training is not None:
        from inkface.receiver.training import apply_training, load_training

        artset = apply_training(artset, load_training(args.training))
    fps = float(args.fps or recording.fps)

    from inkface.receiver import gl

    ctx = gl.create_context()  # before the sink: no GL is a clean error, nothing written
    alpha = see_through(background)
    defer_signals_in(Sink.write)  # a frame's packets are muxed whole
    try:
        with open_sink(args.output, size, fps, alpha=alpha, pixel_format=args.pixel_format) as sink:
            bar = _ProgressBar(sys.stderr, "rendering") if sys.stderr.isatty() else None
            try:
                written = render_recording(
                    recording, artset, sink, fps=fps, frames=args.frames, background=background,
                    progress=bar, ctx=ctx, follow_head=args.follow_head,
                    expressive=args.expressive,
                )  # fmt: skip
            except KeyboardInterrupt:
                if bar is not None:
                    bar.finish()
                raise
            if bar is not None and written < len(frame_schedule(recording, fps, args.frames)):
                bar.finish()  # stopped early: end the bar's line
    finally:
        ctx.release()
    print(_wrote(args.output, written, fps, size), file=sys.stderr)
    return 0


def _wrote(output: str, frames: int, fps: float, size: tuple[int, int]) -> str:
    """The one line a render ends with: where, how many frames, how long."""
    where = {"-": "standard output", "window": "a window", "null": "the null sink"}
    if is_virtualcam(output):
        where[output] = "the virtual camera"
    return (
        f"inkface render: wrote {frames} frames ({frames / fps:.2f} s at {fps:g} fps, "
        f"{size[0]}x{size[1]}) to {where.get(output, output)}"
    )


# What a video file starts with: (offset, bytes). MP4/MOV/3GP, Matroska/WebM, AVI, MPEG-PS.
_VIDEO_MAGIC = ((4, b"ftyp"), (0, b"\x1a\x45\xdf\xa3"), (8, b"AVI "), (0, b"\x00\x00\x01\xba"))
_VIDEO_SUFFIXES = frozenset(
    {".mp4", ".m4v", ".mov", ".mkv", ".webm", ".avi", ".mpg", ".mpeg", ".wmv", ".flv", ".ogv"}
)


def _check_not_video(path: str | os.PathLike[str]) -> None:
    """RenderError, with the command that makes a recording of it, for a video file (one
    that is no recording: its first bytes are a video's, or its name ends as one's)."""
    target = Path(path)
    try:
        if not stat.S_ISREG(target.stat().st_mode):
            return  # missing, a folder, a device: the recording reader names it
        with open(target, "rb") as handle:
            head = handle.read(12)
    except OSError:
        return
    magic = any(head[at : at + len(tag)] == tag for at, tag in _VIDEO_MAGIC)
    if magic or target.suffix.lower() in _VIDEO_SUFFIXES:
        quoted = shlex.quote(str(target))
        recording = shlex.quote(str(target.with_suffix(".ifp").name))
        raise RenderError(
            f"{target} is a video: track it first: inkface track {quoted} -o {recording}"
        )
