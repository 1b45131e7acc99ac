"""``inkface track SOURCE -o REC.ifp``: track a face in a video, image folder or webcam.

Writes the ten parameters per frame as an .ifp recording (``protocol.write_recording``),
and optionally the tracked pixel features as CSV (``--measurements``: one row per frame,
source-frame pixels, empty cells where no face was tracked) and the video with the
features drawn on it (``--overlay``, H.264 MP4). Every output is written atomically and
only when at least one frame was tracked. Ctrl-C or SIGTERM stops the tracking and writes
what was tracked so far.

``--profile FILE``: if FILE exists, the tracker normalises the parameters with that
calibration profile; if not, the source is tracked raw, a profile is calibrated from it
(``sender.profile.calibrate``), saved to FILE, and used to normalise this recording.
``--calibrate S`` with ``--profile FILE``: the profile is calibrated from the first S
seconds only (the user holds a neutral face there), replacing FILE.

This file knows the command line and the output files; the tracking loop is
``inkface.tracking`` (over ``sender.tracker``).
"""

from __future__ import annotations

import argparse
import csv
import io
import logging
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from inkface._signals import defer_signals_in, interrupt_on_signals, raise_if_interrupted
from inkface.protocol import (
    MAX_FPS,
    MIN_FPS,
    InkfaceError,
    Recording,
    check_not_input,
    check_output,
    write_atomic,
    write_recording,
)
from inkface.sender.profile import (
    Profile,
    calibrate,
    load_profile,
    save_profile,
)
from inkface.sender.tracker import FEATURE_COLUMNS, Measurement
from inkface.tracking import TrackedVideo, Tracking, neutral_profile, open_tracking

if TYPE_CHECKING:
    from inkface.sender.overlay import OverlayWriter

logger = logging.getLogger(__name__)


class TrackError(InkfaceError):
    """Tracking produced nothing usable (no face in any frame)."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "source",
        help="video file, image folder, image, webcam index (0, 1, ...) or /dev/videoN, "
        "or 'sample' (the built-in sample video)",
    )
    parser.add_argument(
        "-o", "--output", required=True, type=Path, metavar="REC.ifp", help="recording to write"
    )
    parser.add_argument(
        "--measurements", type=Path, metavar="M.csv", help="per-frame pixel features as CSV"
    )
    parser.add_argument(
        "--overlay", type=Path, metavar="OUT.mp4", help="the video with the tracked features drawn"
    )
    parser.add_argument(
        "--profile",
        type=Path,
        metavar="FILE",
        help="calibration profile: used if it exists, else calibrated from this source and saved",
    )
    parser.add_argument(
        "--calibrate",
        type=float,
        default=None,
        metavar="S",
        help="hold a neutral face for the first S seconds: calibrate the --profile FILE from "
        "them (replacing it) and normalise the recording with it",
    )
    parser.add_argument(
        "--max-frames", type=int, default=0, metavar="N", help="stop after N frames (webcams)"
    )
    parser.add_argument(
        "--fps", type=float, default=None, help="frame rate of an image folder (default 30)"
    )


def format_row(index: int, m: Measurement) -> list[str]:
    """One CSV row: frame index, tracked 0/1, then the feature columns (empty if untracked)."""
    if not m.tracked or m.features is None:
        return [str(index), "0"] + [""] * (len(FEATURE_COLUMNS) - 2)
    return [str(index), "1"] + [f"{v:.3f}" for v in m.features.row()]


def measurements_csv(measurements: list[Measurement]) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(FEATURE_COLUMNS)
    for index, m in enumerate(measurements):
        writer.writerow(format_row(index, m))
    return out.getvalue()


def _check_outputs(args: argparse.Namespace) -> Profile | None:
    """Check every output before any work; the profile to use if ``--profile`` exists.

    An output that is an input (the source, an existing profile) is refused.
    """
    inputs = (args.source, args.profile)
    for path, what in (
        (args.output, "recording"),
        (args.measurements, "measurements"),
        (args.overlay, "overlay video"),
    ):
        if path is not None:
            check_output(path, what)
            check_not_input(path, inputs, what)
    if args.max_frames < 0:
        raise TrackError(f"--max-frames is {args.max_frames}, it must be 0 (all) or more")
    if args.fps is not None and not MIN_FPS <= args.fps <= MAX_FPS:
        raise TrackError(f"--fps is {args.fps:g}, it must be {MIN_FPS:g}..{MAX_FPS:g}")
    if args.calibrate is not None and (args.profile is None or not args.calibrate > 0):
        raise TrackError("--calibrate S needs S > 0 seconds and --profile FILE to store it in")
    if args.profile is None:
        return None
    if args.profile.exists() and args.calibrate is None:
        return load_profile(args.profile)
    check_output(args.profile, "profile")
    return None


def run(args: argparse.Namespace) -> int:
    with interrupt_on_signals():  # SIGTERM as Ctrl-C: what was tracked is written
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    from inkface.sample_video import ProgressLine, resolve_source

    profile = _check_outputs(args)
    progress = ProgressLine("inkface track: rendering the built-in sample video (first use)")
    args.source = resolve_source(args.source, progress=progress if sys.stderr.isatty() else None)
    with open_tracking(
        args.source, profile=profile, fps=args.fps, max_frames=args.max_frames
    ) as tracking:
        _check_rate(tracking)
        overlay = None
        try:
            if args.overlay is not None:
                from inkface.sender.overlay import OverlayWriter

                defer_signals_in(OverlayWriter.write)  # a frame's packets are muxed whole

                overlay = OverlayWriter(args.overlay, tracking.fps, tracking.size)
            video = _track(tracking, overlay)
            recording = _recording(args, video, profile)
            if overlay is not None:
                overlay.close()
                overlay = None
            write_recording(args.output, recording)
            if args.measurements is not None:
                data = measurements_csv(video.measurements).encode("utf-8")
                write_atomic(args.measurements, data, "measurements")
        finally:
            if overlay is not None:
                overlay.abort()
    tracked = video.tracked
    print(
        f"{args.output}: {len(video)} frames, {int(tracked.sum())} tracked "
        f"({100.0 * tracked.mean():.1f}%) at {video.fps:g} fps"
    )
    return 0


def _check_rate(tracking: Tracking) -> None:
    if not MIN_FPS <= tracking.fps <= MAX_FPS:
        raise TrackError(
            f"{tracking.description} runs at {tracking.fps:g} fps; a recording holds "
            f"{MIN_FPS:g}..{MAX_FPS:g}"
        )


def _track(tracking: Tracking, overlay: OverlayWriter | None) -> TrackedVideo:
    """Every frame until the source ends or Ctrl-C, each drawn into ``overlay`` as it is
    tracked; TrackError when no face was tracked in any."""
    try:
        for frame in tracking:
            raise_if_interrupted()  # a SIGTERM that PyAV's file callback swallowed
            if overlay is not None:
                from inkface.sender.overlay import draw_measurement

                assert frame.image is not None
                overlay.write(draw_measurement(frame.image, frame.measurement, str(frame.index)))
    except KeyboardInterrupt:
        logger.warning(
            "interrupted after %d frames; writing what was tracked", len(tracking.result())
        )
    video = tracking.result()
    if not video.tracked.any():
        raise TrackError(f"no face found in {video.description} ({len(video)} frames)")
    return video


def _recording(args: argparse.Namespace, video: TrackedVideo, profile: Profile | None) -> Recording:
    """The recording, normalised by the profile, or by one calibrated from this video
    and saved to ``--profile`` (when that file did not exist)."""
    tracked = video.tracked
    if args.profile is not None and profile is None:
        raw = video.raw_parameters()
        if args.calibrate is not None:
            profile = neutral_profile(video, args.calibrate)
        else:
            profile = calibrate(raw, tracked, source=video.description)
        save_profile(args.profile, profile)
        logger.info("calibrated %s from %d tracked frames", args.profile, profile.frames)
        params = profile.normalise(raw)
    else:
        params = video.parameters()
    metadata: dict[str, object] = {
        "source": video.description,
        "tool": "inkface track",
        "size": list(video.size),
        "normalised": profile is not None,
    }
    if args.profile is not None:
        metadata["profile"] = str(args.profile)
    return Recording.from_parameters(video.fps, params, tracked, metadata=metadata)
