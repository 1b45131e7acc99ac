"""``inkface artset from-video VIDEO -o DIR``: an art set made of the user's own face.

The paper's "Photoreal" style: the drawings are crops of video frames. This file knows
how to pick frames, align them and write them as an art set (``docs/architecture.md``,
"Art sets"); it tracks with ``inkface.tracking.track_video`` (the sender's tracker) and
knows nothing about rendering. It writes files only; check the result with
``inkface artset validate DIR`` (sender/ does not import the receiver).

Steps:

1. Track every frame (up to ``--max-frames``); keep each tracked frame's raw parameters
   and feature points.
2. Pick the frames. The head comes from the most *neutral* frame (nearest the median
   expression, in standardised eye + mouth parameters). By default the mouth drawings
   (6) and the eye drawings (4) are chosen by farthest-point sampling in the standardised
   mouth (k = 3) and eye (k = 4) parameter spaces, starting from the neutral frame and
   taking the extremes of each parameter first, so they span the user's tracked expressions
   (skipping implausible frames: mistracked, or the head pitched so far that the crop would
   miss the feature; an expression the face holds is never taken for mistracking);
   ``--mouth-frames`` / ``--eye-frames`` / ``--head-frame`` choose them by frame index
   instead (0-based decode order).
3. Align: each chosen frame is warped by the similarity that puts its pupils on the
   canvas pupils (IPD ``IPD`` px, horizontal, midpoint at ``PUPILS``), so head roll, scale
   and position drop out.
4. Regions around the eyes and the mouth of the neutral frame (in IPD units), drawings =
   the aligned frames cropped to the regions (opaque); the head = the aligned neutral frame
   with an oval, feathered alpha and feathered holes over both regions.
5. Control lines from the tracked features (aligned into each drawing's pixels): per eye a
   short horizontal line through the upper lid point, the lower lid point, the brow point
   and the pupil (8 lines); for the mouth the outline corner -> upper lip -> corner ->
   lower lip -> corner (4 lines). Training points: the tracker's raw parameters at that
   frame (physical units, ``docs/protocol.md``).
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from inkface.authoring._from_video_geometry import (
    CANVAS,
    IPD,
    PUPILS,
    Frame,
    align,
    apply,
    eye_lines,
    head_cutout,
    mouth_lines,
    regions,
    similarity,
)
from inkface.protocol import EYES_SLICE, MOUTH_SLICE, InkfaceError, write_atomic
from inkface.receiver.images import write_png
from inkface.sender.capture import open_source
from inkface.sender.tracker import Features
from inkface.tracking import track_video

MAX_DRAWINGS = 32  # per part; more only slows the renderer
_FAR = 3.5  # robust standard deviations: beyond, a frame must be held to be picked
_HOLD = 3  # consecutive frames: an expression held this long is no tracking error

__all__ = ["FromVideoError", "build_from_video", "configure", "run"]


class FromVideoError(InkfaceError):
    """The video gives no usable art set (too few tracked frames, a bad frame index)."""


@dataclass(frozen=True)
class _Sample:
    index: int
    params: npt.NDArray[np.float64]  # (10,) raw physical parameters
    features: Features


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("video", metavar="VIDEO", help="video file (or image folder) of your face")
    parser.add_argument(
        "-o",
        "--output",
        required=True,
        type=Path,
        metavar="DIR",
        help="folder to write the art set into",
    )
    parser.add_argument("--name", default=None, help="the set's name (default: the folder's name)")
    parser.add_argument(
        "--mouth-frames",
        default=None,
        metavar="N,N,...",
        help="frame indices for the mouth drawings (default: 6 picked to span your mouth)",
    )
    parser.add_argument(
        "--eye-frames",
        default=None,
        metavar="N,N,...",
        help="frame indices for the eye drawings (default: 4 picked to span your eyes/brows)",
    )
    parser.add_argument(
        "--head-frame",
        type=int,
        default=None,
        metavar="N",
        help="frame index for the head (default: the most neutral tracked frame)",
    )
    parser.add_argument(
        "--mouths",
        type=int,
        default=6,
        metavar="N",
        help="how many mouth drawings to pick (default 6)",
    )
    parser.add_argument(
        "--eyes", type=int, default=4, metavar="N", help="how many eye drawings to pick (default 4)"
    )
    parser.add_argument(
        "--max-frames", type=int, default=None, metavar="N", help="track at most N frames"
    )


def run(args: argparse.Namespace) -> int:
    summary = build_from_video(
        args.video,
        args.output,
        name=args.name,
        mouth_frames=_indices(args.mouth_frames, "--mouth-frames"),
        eye_frames=_indices(args.eye_frames, "--eye-frames"),
        head_frame=args.head_frame,
        mouths=args.mouths,
        eyes=args.eyes,
        max_frames=args.max_frames,
    )
    print(
        f"{args.output}: art set {summary['name']!r} from "
        f"{summary['tracked']}/{summary['frames']} tracked frames; head frame {summary['head']}, "
        f"eye frames {summary['eyes']}, mouth frames {summary['mouths']}"
    )
    print(
        f"check it: inkface artset validate {args.output}; "
        f"inkface artset preview {args.output} -o sheet.png"
    )
    return 0


def _indices(text: str | None, option: str) -> list[int] | None:
    if text is None:
        return None
    try:
        values = [int(v) for v in text.replace(" ", "").split(",") if v]
    except ValueError:
        raise FromVideoError(
            f"{option} must be comma-separated frame numbers, got {text!r}"
        ) from None
    if not values or any(v < 0 for v in values):
        raise FromVideoError(f"{option} must list frame numbers >= 0, got {text!r}")
    return values


# -- the pipeline ----------------------------------------------------------------------


def build_from_video(
    video: str | Path,
    output: str | Path,
    *,
    name: str | None = None,
    mouth_frames: list[int] | None = None,
    eye_frames: list[int] | None = None,
    head_frame: int | None = None,
    mouths: int = 6,
    eyes: int = 4,
    max_frames: int | None = None,
) -> dict[str, object]:
    """Track ``video``, pick and align frames, write the art set into ``output``.

    Returns a summary: name, frames, tracked, head, eyes, mouths (the frame indices).
    """
    output = Path(output)
    _check_counts(mouths=mouths, eyes=eyes, max_frames=max_frames)
    _check_output(output)  # before the slow tracking, not after
    samples, total = _track(video, max_frames)
    if len(samples) < 3:
        raise FromVideoError(
            f"{video}: only {len(samples)} of {total} frames tracked; at least 3 are needed"
        )
    by_index = {s.index: s for s in samples}

    def chosen(indices: list[int] | None, option: str) -> list[_Sample] | None:
        if indices is None:
            return None
        missing = [i for i in indices if i not in by_index]
        if missing:
            raise FromVideoError(
                f"{option}: frame(s) {', '.join(map(str, missing))} of {video} "
                f"were not tracked (or are past its {total} frames)"
            )
        if len(set(indices)) != len(indices):
            raise FromVideoError(f"{option}: frame numbers repeat: {indices}")
        return [by_index[i] for i in indices]

    given_head = chosen(None if head_frame is None else [head_frame], "--head-frame")
    head = given_head[0] if given_head else _most_neutral(samples)
    eye_picks = chosen(eye_frames, "--eye-frames") or _spread(samples, head, EYES_SLICE, eyes)
    mouth_picks = chosen(mouth_frames, "--mouth-frames") or _spread(
        samples, head, MOUTH_SLICE, mouths
    )
    wanted = {head.index, *(s.index for s in eye_picks), *(s.index for s in mouth_picks)}
    frames = _grab(video, wanted)

    set_name = name or output.resolve().name
    staging = Path(tempfile.mkdtemp(prefix=f".{output.name}.", suffix=".tmp", dir=output.parent))
    try:
        _write_set(staging, set_name, video, frames, head, (eye_picks, mouth_picks))
        _install(staging, output)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return {
        "name": set_name,
        "frames": total,
        "tracked": len(samples),
        "head": head.index,
        "eyes": [s.index for s in eye_picks],
        "mouths": [s.index for s in mouth_picks],
    }


def _write_set(
    folder: Path,
    set_name: str,
    video: str | Path,
    frames: dict[int, Frame],
    head: _Sample,
    chosen: tuple[list[_Sample], list[_Sample]],
) -> None:
    """Write the head, the part drawings and artset.toml into ``folder``."""
    eye_picks, mouth_picks = chosen
    eyes_region, mouth_region = regions(head.features)
    toml = [
        f"# Made by `inkface artset from-video` from {Path(video).name} "
        "(frame numbers: 0-based decode order).",
        "format = 1",
        "",
        "[meta]",
        f"name = {_quote(set_name)}",
        'style = "photoreal (video frames)"',
        f"author = {_quote('inkface artset from-video: ' + Path(video).name)}",
        'licence = "as the source video"',
        f"canvas = [{CANVAS[0]}, {CANVAS[1]}]",
        "",
        "[layout]",
        f"pupil_midpoint = [{PUPILS[0]:.1f}, {PUPILS[1]:.1f}]",
        "neutral_pupil = [0.5, 0.45]",
        f"eyes = [{', '.join(map(str, eyes_region))}]",
        f"mouth = [{', '.join(map(str, mouth_region))}]",
    ]
    head_image = head_cutout(align(frames[head.index], head.features), eyes_region, mouth_region)
    write_png(folder / "head.png", head_image, compress_level=9)
    toml += ["", "[[heads]]", 'name = "head"', 'image = "head.png"', f"# frame {head.index}"]
    for part, picks, region, slice_, lines_of in (
        ("eyes", eye_picks, eyes_region, EYES_SLICE, eye_lines),
        ("mouths", mouth_picks, mouth_region, MOUTH_SLICE, mouth_lines),
    ):
        for sample in picks:
            aligned = align(frames[sample.index], sample.features)
            x, y, w, h = region
            crop = aligned[y : y + h, x : x + w]
            rgba = np.dstack([crop, np.full(crop.shape[:2], 255, np.uint8)])
            drawing = f"{part}_{sample.index:05d}"
            write_png(folder / f"{drawing}.png", rgba, compress_level=9)
            transform = similarity(sample.features)
            lines = [
                (apply(transform, p) - (x, y), apply(transform, q) - (x, y))
                for p, q in lines_of(sample.features)
            ]
            training = sample.params[slice_]
            toml += [
                "",
                f"[[{part}]]",
                f'name = "frame_{sample.index:05d}"',
                f'image = "{drawing}.png"',
                f"training = [{', '.join(f'{v:.4f}' for v in training)}]",
                "lines = [",
            ]
            toml += [f"  [[{p[0]:.2f}, {p[1]:.2f}], [{q[0]:.2f}, {q[1]:.2f}]]," for p, q in lines]
            toml.append("]")
    text = "\n".join(toml) + "\n"
    write_atomic(folder / "artset.toml", text.encode("utf-8"), "manifest", durable=False)


def _check_counts(*, mouths: int, eyes: int, max_frames: int | None) -> None:
    for option, value in (("--mouths", mouths), ("--eyes", eyes)):
        if not 1 <= value <= MAX_DRAWINGS:
            raise FromVideoError(f"{option} is {value}, it must be 1..{MAX_DRAWINGS}")
    if max_frames is not None and max_frames < 3:
        raise FromVideoError(f"--max-frames is {max_frames}, it must be at least 3")


def _check_output(output: Path) -> None:
    """FromVideoError unless ``output`` can become the new set (see ``_install``)."""
    parent = output.parent
    if not parent.is_dir():
        raise FromVideoError(f"cannot write art set {output}: folder {parent} does not exist")
    if output.exists() and not output.is_dir():
        raise FromVideoError(f"cannot write art set {output}: it is a file, not a folder")
    if output.is_dir() and any(output.iterdir()) and not (output / "artset.toml").is_file():
        raise FromVideoError(
            f"cannot write art set {output}: the folder holds files and is not an art set"
        )


def _install(staging: Path, output: Path) -> None:
    """Replace ``output`` (absent, empty, or an earlier art set) by ``staging`` at once."""
    os.chmod(staging, 0o755)  # mkdtemp makes it private
    old: Path | None = None
    if output.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{output.name}.", suffix=".old", dir=output.parent))
        os.replace(output, old / "set")
    os.replace(staging, output)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _track(video: str | Path, max_frames: int | None) -> tuple[list[_Sample], int]:
    """The usable tracked frames (features and finite raw parameters), and the count of
    frames tracked."""
    tracked = track_video(video, max_frames=max_frames)
    samples = [
        _Sample(frame.index, np.asarray(m.raw_parameters, np.float64).copy(), m.features)
        for frame in tracked.frames
        if (m := frame.measurement).tracked
        and m.features is not None
        and np.isfinite(m.raw_parameters).all()
    ]
    return samples, len(tracked)


def _grab(video: str | Path, wanted: set[int]) -> dict[int, Frame]:
    frames: dict[int, Frame] = {}
    last = max(wanted)
    with open_source(str(video)) as source:
        for index, frame in enumerate(source):
            if index in wanted:
                frames[index] = frame.copy()
            if index >= last:
                break
    if len(frames) != len(wanted):
        raise FromVideoError(
            f"{video}: could not decode frame(s) {sorted(wanted - set(frames))} again"
        )
    return frames


def _standardised(samples: list[_Sample], part: slice) -> npt.NDArray[np.float64]:
    values = np.stack([s.params[part] for s in samples])
    spread = values.std(axis=0)
    return (values - np.median(values, axis=0)) / np.where(spread > 1e-9, spread, 1.0)


def _most_neutral(samples: list[_Sample]) -> _Sample:
    both = np.concatenate(
        [_standardised(samples, EYES_SLICE), _standardised(samples, MOUTH_SLICE)], axis=1
    )
    return samples[int(np.argmin(np.sum(both**2, axis=1)))]


def _plausible(samples: list[_Sample], part: slice) -> list[bool]:
    """Which samples may be picked for a part: farthest-point sampling loves outliers, and
    the outliers of a tracked video are mostly mistracked frames or a pitched head (whose
    crop would miss the feature). Skipped: a frame with a parameter of the part more than
    3.5 robust standard deviations (median, MAD) from the video's that the face does not
    *hold* (``_held``), and a frame whose mouth centre is more than 0.2 IPD from its usual
    place relative to the pupils. Holding is what tells an expression from a tracking error:
    the MAD measures the resting face, so a wide-open mouth held for a third of the video
    lies 5-6 MADs out, as far as a mouth corner that slips onto the cheek for a few frames."""
    values = np.stack([s.params[part] for s in samples])
    median = np.median(values, axis=0)
    mad = 1.4826 * np.median(np.abs(values - median), axis=0)
    scale = np.where(mad > 1e-9, mad, np.inf)
    near = np.all(np.abs(values - median) <= _FAR * scale, axis=1)
    held = _held(np.array([s.index for s in samples]), values, scale)
    offsets = []
    for sample in samples:
        f = sample.features
        matrix = similarity(f)
        centre = (apply(matrix, f.mouth_left) + apply(matrix, f.mouth_right)) / 2
        offsets.append((centre - PUPILS) / IPD)
    offset = np.stack(offsets)
    shift = np.hypot(*(offset - np.median(offset, axis=0)).T)
    return [bool(ok) for ok in (near | held) & (shift <= 0.2)]


def _held(
    index: npt.NDArray[np.int_], values: npt.NDArray[np.float64], scale: npt.NDArray[np.float64]
) -> npt.NDArray[np.bool_]:
    """(n,) which samples lie in a run of ``_HOLD`` consecutive frames (``index``, decode
    order) over which every parameter (``values``, (n, k)) varies by at most ``scale`` (k,)."""
    count = len(index)
    if count < _HOLD:
        return np.zeros(count, bool)
    windows = np.lib.stride_tricks.sliding_window_view(values, _HOLD, axis=0)  # (n-H+1, k, H)
    steady = np.all(np.ptp(windows, axis=2) <= scale, axis=1)
    steady &= index[_HOLD - 1 :] - index[: count - _HOLD + 1] == _HOLD - 1
    return np.convolve(steady.astype(int), np.ones(_HOLD, int))[:count] > 0


def _spread(samples: list[_Sample], start: _Sample, part: slice, count: int) -> list[_Sample]:
    """``count`` samples by farthest-point sampling in the part's standardised space,
    starting from ``start``, among the plausible samples (``_plausible``): first among the
    extremes (the lowest and highest plausible value of each parameter), then among all.
    The renderer maps an expression outside the training points' hull to the nearest hull
    point, so the extremes go in first: closed to wide open, pursed to a smile."""
    points = _standardised(samples, part)
    allowed = np.array(_plausible(samples, part))
    allowed[samples.index(start)] = True
    candidates = np.flatnonzero(allowed)
    extremes = candidates[
        np.unique(np.concatenate([points[candidates].argmin(0), points[candidates].argmax(0)]))
    ]
    picked = [samples.index(start)]
    for pool in (extremes, candidates):
        picked = _farthest(points, pool, picked, count)
    return [samples[i] for i in picked]


def _farthest(
    points: npt.NDArray[np.float64], pool: npt.NDArray[np.int_], picked: list[int], count: int
) -> list[int]:
    """``picked`` (indices into ``points``) grown to ``count`` by farthest-point sampling
    among ``pool``; it stops early when every point of the pool is already covered."""
    picked = list(picked)
    candidates = points[pool]
    distance = np.min([np.sum((candidates - points[i]) ** 2, axis=1) for i in picked], axis=0)
    while len(picked) < count:
        best = int(np.argmax(distance))
        if distance[best] <= 1e-12:
            break
        picked.append(int(pool[best]))
        distance = np.minimum(distance, np.sum((candidates - candidates[best]) ** 2, axis=1))
    return picked


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'
