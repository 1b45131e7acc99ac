"""``inkface artset from-video VIDEO -o DIR``: an art set made of the user's own face.

The paper's "Photoreal" style: the drawings are crops of video frames. This file knows
how to pick frames, align them and write them as an art set (``docs/architecture.md``,
"Art sets"); it uses the tracker (``sender.tracker.FaceTracker``) for the features and
knows nothing about rendering. It writes files only; check the result with
``inkface artset validate DIR`` (sender/ does not import the receiver).

Steps:

1. Track every frame (up to ``--max-frames``); keep each tracked frame's raw parameters
   and feature points.
2. Pick the frames. The head comes from the most *neutral* frame (nearest the median
   expression, in standardised eye + mouth parameters). By default the mouth drawings
   (6) and the eye drawings (4) are chosen by farthest-point sampling in the standardised
   mouth (k = 3) and eye (k = 4) parameter spaces, starting from the neutral frame, so they
   span the user's tracked expressions (skipping implausible frames: mistracked, or the
   head pitched so far that the crop would miss the feature); ``--mouth-frames`` /
   ``--eye-frames`` / ``--head-frame`` choose them by frame index instead (0-based decode order).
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
import math
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from protocol import EYES_SLICE, MOUTH_SLICE, InkfaceError, write_atomic
from receiver.images import write_png

from .capture import open_source
from .tracker import FaceTracker, Features

MAX_DRAWINGS = 32  # per part; more only slows the renderer

__all__ = ["FromVideoError", "build_from_video", "configure", "run"]

IPD = 128.0  # canvas pixels between the pupils
CANVAS = (448, 512)  # width, height
PUPILS = (224.0, 200.0)  # canvas position of the pupil midpoint
FEATHER = 0.12  # IPD, the holes' feather

Frame = npt.NDArray[np.uint8]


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

    head = (
        chosen([head_frame], "--head-frame")[0]
        if head_frame is not None
        else _most_neutral(samples)
    )  # type: ignore[index]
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
    picks: tuple[list[_Sample], list[_Sample]],
) -> None:
    """Write the head, the part drawings and artset.toml into ``folder``."""
    eye_picks, mouth_picks = picks
    eyes_region, mouth_region = _regions(head)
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
    head_image = _head(_align(frames[head.index], head.features), eyes_region, mouth_region)
    write_png(folder / "head.png", head_image, compress_level=9)
    toml += ["", "[[heads]]", 'name = "head"', 'image = "head.png"', f"# frame {head.index}"]
    for part, picks, region, slice_, lines_of in (
        ("eyes", eye_picks, eyes_region, EYES_SLICE, _eye_lines),
        ("mouths", mouth_picks, mouth_region, MOUTH_SLICE, _mouth_lines),
    ):
        for sample in picks:
            aligned = _align(frames[sample.index], sample.features)
            x, y, w, h = region
            crop = aligned[y : y + h, x : x + w]
            rgba = np.dstack([crop, np.full(crop.shape[:2], 255, np.uint8)])
            drawing = f"{part}_{sample.index:05d}"
            write_png(folder / f"{drawing}.png", rgba, compress_level=9)
            transform = _similarity(sample.features)
            lines = [
                (_apply(transform, p) - (x, y), _apply(transform, q) - (x, y))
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
    tracker = FaceTracker()
    samples: list[_Sample] = []
    total = 0
    with open_source(str(video)) as source:
        for index, frame in enumerate(source):
            if max_frames is not None and index >= max_frames:
                break
            total += 1
            m = tracker.update(frame)
            if m.tracked and m.features is not None and np.isfinite(m.raw_parameters).all():
                samples.append(
                    _Sample(index, np.asarray(m.raw_parameters, np.float64).copy(), m.features)
                )
    return samples, total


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
    crop would miss the feature). Kept: every parameter of the part within 3.5 robust
    standard deviations (median, MAD) of the video's, and the mouth centre within 0.2 IPD
    of its usual place relative to the pupils."""
    values = np.stack([s.params[part] for s in samples])
    median = np.median(values, axis=0)
    mad = 1.4826 * np.median(np.abs(values - median), axis=0)
    z = np.abs(values - median) / np.where(mad > 1e-9, mad, np.inf)
    offsets = []
    for sample in samples:
        f = sample.features
        matrix = _similarity(f)
        centre = (_apply(matrix, f.mouth_left) + _apply(matrix, f.mouth_right)) / 2
        offsets.append((centre - PUPILS) / IPD)
    offset = np.stack(offsets)
    shift = np.hypot(*(offset - np.median(offset, axis=0)).T)
    return [
        bool(a) and bool(b) for a, b in zip(np.all(z <= 3.5, axis=1), shift <= 0.2, strict=True)
    ]


def _spread(samples: list[_Sample], start: _Sample, part: slice, count: int) -> list[_Sample]:
    """``count`` samples by farthest-point sampling in the part's standardised space,
    starting from ``start``, among the plausible samples (``_plausible``)."""
    points = _standardised(samples, part)
    allowed = np.array(_plausible(samples, part))
    allowed[samples.index(start)] = True
    picked = [samples.index(start)]
    distance = np.sum((points - points[picked[0]]) ** 2, axis=1)
    distance[~allowed] = -1.0
    while len(picked) < min(count, int(allowed.sum())):
        nxt = int(np.argmax(distance))
        if distance[nxt] <= 1e-12:
            break
        picked.append(nxt)
        distance = np.minimum(distance, np.sum((points - points[nxt]) ** 2, axis=1))
        distance[~allowed] = -1.0
    return [samples[i] for i in picked]


# -- geometry ----------------------------------------------------------------------------


def _similarity(features: Features) -> npt.NDArray[np.float64]:
    """2x3 matrix: frame pixels -> canvas pixels, pupils onto the canvas pupils.

    The subject's right pupil is on the viewer's left: it goes to (PUPILS - IPD/2, y)."""
    src_a, src_b = (
        np.asarray(features.pupil_right, np.float64),
        np.asarray(features.pupil_left, np.float64),
    )
    dst_a = np.array([PUPILS[0] - IPD / 2, PUPILS[1]])
    dst_b = np.array([PUPILS[0] + IPD / 2, PUPILS[1]])
    s, d = src_b - src_a, dst_b - dst_a
    scale = math.hypot(*d) / max(math.hypot(*s), 1e-9)
    angle = math.atan2(d[1], d[0]) - math.atan2(s[1], s[0])
    c, si = scale * math.cos(angle), scale * math.sin(angle)
    rot = np.array([[c, -si], [si, c]])
    shift = dst_a - rot @ src_a
    return np.concatenate([rot, shift[:, None]], axis=1)


def _apply(matrix: npt.NDArray[np.float64], point: npt.ArrayLike) -> npt.NDArray[np.float64]:
    p = np.asarray(point, np.float64)
    return matrix[:, :2] @ p + matrix[:, 2]


def _align(frame: Frame, features: Features) -> Frame:
    """The frame warped into canvas pixels, RGB (pixel centres at +0.5 on both sides)."""
    matrix = _similarity(features)
    # cv2 puts pixel centres at integers; our coordinates put them at +0.5
    shift = (
        np.array([[1, 0, -0.5], [0, 1, -0.5], [0, 0, 1]])
        @ np.vstack([matrix, [0, 0, 1]])
        @ np.array([[1, 0, 0.5], [0, 1, 0.5], [0, 0, 1]])
    )
    warped = cv2.warpAffine(
        frame, shift[:2], CANVAS, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT101
    )
    return cv2.cvtColor(warped, cv2.COLOR_BGR2RGB)


def _regions(head: _Sample) -> tuple[tuple[int, int, int, int], tuple[int, int, int, int]]:
    px, py = PUPILS
    eyes = (int(px - 1.0 * IPD), int(py - 0.62 * IPD), int(2.0 * IPD), int(0.95 * IPD))
    matrix = _similarity(head.features)
    corners = (
        _apply(matrix, head.features.mouth_left) + _apply(matrix, head.features.mouth_right)
    ) / 2
    mx, my = float(corners[0]), float(corners[1])
    top = max(int(my - 0.38 * IPD), eyes[1] + eyes[3] + 4)
    bottom = min(int(my + 0.85 * IPD), CANVAS[1] - 4)
    half = int(0.8 * IPD)
    left = min(max(int(mx) - half, 4), CANVAS[0] - 4 - 2 * half)
    mouth = (left, top, 2 * half, max(bottom - top, 16))
    return eyes, mouth


def _head(
    rgb: Frame, eyes: tuple[int, int, int, int], mouth: tuple[int, int, int, int]
) -> npt.NDArray[np.uint8]:
    """RGBA: an oval cut-out of the face holding both regions, feathered, with holes."""
    h, w = rgb.shape[:2]
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64) + 0.5
    cx, cy = PUPILS[0], PUPILS[1] + 0.5 * IPD
    rx, ry = 1.45 * IPD, 1.95 * IPD
    feather = FEATHER * IPD
    scale = 1.0
    for x, y, rw, rh in (eyes, mouth):
        for qx, qy in ((x, y), (x + rw, y), (x, y + rh), (x + rw, y + rh)):
            scale = max(
                scale, math.hypot((qx - cx) / (rx - feather), (qy - cy) / (ry - feather)) * 1.02
            )
    rx, ry = rx * scale, ry * scale
    radial = np.hypot((xs - cx) / rx, (ys - cy) / ry)
    alpha = _smoothstep((1.0 - radial) * min(rx, ry) / feather)
    for x, y, rw, rh in (eyes, mouth):
        radius = min(rw, rh) * 0.35
        qx = np.abs(xs - (x + rw / 2)) - (rw / 2 - radius)
        qy = np.abs(ys - (y + rh / 2)) - (rh / 2 - radius)
        outside = np.hypot(np.maximum(qx, 0), np.maximum(qy, 0)) + np.minimum(np.maximum(qx, qy), 0)
        alpha *= 1.0 - _smoothstep((radius - outside) / feather)
    return np.dstack([rgb, np.floor(alpha * 255.0 + 0.5).astype(np.uint8)])


def _smoothstep(x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    s = np.clip(x, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def _eye_lines(f: Features) -> list[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]]:
    """Per eye (viewer's left first): short lines through the upper lid, the lower lid, the
    brow and the pupil, along the face's horizontal axis (frame pixels)."""
    axis = np.asarray(f.pupil_left, np.float64) - np.asarray(f.pupil_right, np.float64)
    ipd = max(float(np.hypot(*axis)), 1e-6)
    axis = axis / ipd
    lines = []
    for top, bottom, brow, pupil in (
        (f.eyelid_right_top, f.eyelid_right_bottom, f.brow_right, f.pupil_right),
        (f.eyelid_left_top, f.eyelid_left_bottom, f.brow_left, f.pupil_left),
    ):
        for point, half in ((top, 0.13), (bottom, 0.13), (brow, 0.18), (pupil, 0.06)):
            p = np.asarray(point, np.float64)
            lines.append((p - axis * half * ipd, p + axis * half * ipd))
    return lines


def _mouth_lines(f: Features) -> list[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]]:
    """Corner (viewer's left) -> upper lip -> corner -> lower lip -> corner (frame pixels)."""
    a = np.asarray(f.mouth_right, np.float64)  # the subject's right corner: viewer's left
    b = np.asarray(f.mouth_left, np.float64)
    up = np.asarray(f.lip_upper, np.float64)
    low = np.asarray(f.lip_lower, np.float64)
    return [(a, up), (up, b), (b, low), (low, a)]


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'
