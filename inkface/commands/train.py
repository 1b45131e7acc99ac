"""``inkface train``: associate each drawing of an art set with the user's own frames.

Tracks the user's sample video once, takes the frames named with ``--pick`` and/or
proposes frames with ``--auto`` (``receiver.training.propose_frames``), writes a
training profile, prints the leave-one-out evaluation, and optionally a contact sheet
(each drawing next to the frame chosen for it, with the tracked features drawn).
Frame numbers are 0-based, in decode order (as in ``inkface track --measurements``).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import cv2
import numpy as np
import numpy.typing as npt

from inkface._options import add_artset
from inkface.protocol import check_output
from inkface.receiver.artset import ArtSet, Part, load_artset
from inkface.receiver.images import write_png
from inkface.receiver.training import (
    How,
    PartName,
    TrainingError,
    TrainingPick,
    TrainingProfile,
    evaluate,
    neutral_for,
    part_name,
    picks_from_frames,
    propose_frames,
    save_training,
    shifted_default,
)
from inkface.sender.capture import open_source
from inkface.sender.profile import load_profile
from inkface.sender.tracker import Features
from inkface.tracking import track_video

logger = logging.getLogger(__name__)


def configure(parser: argparse.ArgumentParser) -> None:
    add_artset(parser, required=True, help="art set name (inkface artset list) or folder")
    parser.add_argument(
        "--video",
        required=True,
        metavar="VIDEO",
        help="the user's sample footage (video file or image folder)",
    )
    parser.add_argument(
        "-o", "--output", required=True, metavar="PROFILE.json", help="training profile to write"
    )
    parser.add_argument(
        "--pick",
        action="append",
        default=[],
        metavar="PART:DRAWING=FRAME",
        help="use FRAME (0-based) for that drawing, e.g. mouth:smile=112 (repeatable)",
    )
    parser.add_argument(
        "--auto", action="store_true", help="propose frames for every drawing not given with --pick"
    )
    parser.add_argument(
        "--profile",
        metavar="FILE",
        help="calibration profile for the tracker (inkface track --profile)",
    )
    parser.add_argument(
        "--sheet",
        metavar="SHEET.png",
        help="write a contact sheet PNG: each drawing beside its frame",
    )
    parser.add_argument("--json", action="store_true", help="print the evaluation as JSON")


@dataclass(frozen=True)
class _Track:
    parameters: npt.NDArray[np.float64]  # (N, 10), NaN where not tracked
    tracked: npt.NDArray[np.bool_]
    features: list[Features | None]
    fps: float
    profiled: bool  # parameters were normalised by a calibration profile


def run(args: argparse.Namespace) -> int:
    artset = load_artset(args.artset)
    picks = _parse_picks(args.pick, artset)
    if not picks and not args.auto:
        raise TrainingError(
            "nothing to train: name frames with --pick PART:DRAWING=FRAME, or use --auto"
        )
    check_output(args.output, "training profile")  # before the slow tracking, not after
    if args.sheet:
        check_output(args.sheet, "contact sheet")
    track = _track(args.video, args.profile)
    profile = _train(artset, track, picks, args.auto, str(args.video))
    save_training(args.output, profile)
    report = _evaluation(profile, artset)
    if args.sheet:
        _write_sheet(Path(args.sheet), artset, profile, args.video, track)
    _print(report, args.json, args.output)
    return 0


def _parse_picks(words: Sequence[str], artset: ArtSet) -> dict[tuple[PartName, str], int]:
    picks: dict[tuple[PartName, str], int] = {}
    for word in words:
        head, _, frame_text = word.partition("=")
        part_text, _, drawing = head.partition(":")
        if not frame_text or not drawing:
            raise TrainingError(
                f"--pick {word!r}: expected PART:DRAWING=FRAME, e.g. mouth:smile=112"
            )
        part = part_name(part_text)
        names = [d.name for d in _part(artset, part).drawings]
        if drawing not in names:
            raise TrainingError(
                f"--pick {word!r}: art set {artset.name!r} has no {part} drawing "
                f"{drawing!r} (it has {', '.join(names)})"
            )
        try:
            picks[(part, drawing)] = int(frame_text)
        except ValueError:
            raise TrainingError(
                f"--pick {word!r}: frame {frame_text!r} is not a whole number"
            ) from None
    return picks


def _part(artset: ArtSet, part: PartName) -> Part:
    return artset.eyes if part == "eyes" else artset.part(part)


def _track(video: str, profile_path: str | None) -> _Track:
    profile = load_profile(profile_path) if profile_path else None
    tracked = track_video(video, profile=profile)
    if not len(tracked):
        raise TrainingError(f"{video}: no frames")
    if not tracked.tracked.any():
        raise TrainingError(f"{video}: no face was tracked in any of its {len(tracked)} frames")
    return _Track(
        tracked.parameters(),
        tracked.tracked,
        [m.features for m in tracked.measurements],
        tracked.fps,
        profile is not None,
    )


def _train(
    artset: ArtSet, track: _Track, picks: dict[tuple[PartName, str], int], auto: bool, source: str
) -> TrainingProfile:
    chosen: list[TrainingPick] = []
    for part in (part_name(p.name) for p in artset.drawn_parts):
        chosen.extend(_train_part(artset, part, track, picks, auto))
    return TrainingProfile(artset.name, source, float(track.fps), tuple(chosen))


def _train_part(
    artset: ArtSet,
    part: PartName,
    track: _Track,
    picks: dict[tuple[PartName, str], int],
    auto: bool,
) -> list[TrainingPick]:
    drawings = _part(artset, part).drawings
    names = [d.name for d in drawings]
    fixed = {names.index(d): f for (p, d), f in picks.items() if p == part}
    for drawing, frame in fixed.items():
        _check_frame(track, frame, f"{part} {names[drawing]!r}")
    observed = track.parameters[:, list(_part(artset, part).parameter_indices)]
    frames = dict(fixed)
    shifted: list[TrainingPick] = []
    if auto:
        defaults = np.stack([d.training for d in drawings])
        neutral = neutral_for(part)
        rest = neutral if track.profiled else _rest_face(observed, track)
        frames = propose_frames(defaults, observed, track.tracked, neutral, fixed, rest)
        shifted = [
            TrainingPick(
                part,
                names[d],
                None,
                tuple(map(float, shifted_default(defaults[d], neutral, rest))),
                "shifted",
            )
            for d in range(len(drawings))
            if d not in frames
        ]
    how: dict[int, How] = {d: ("pick" if d in fixed else "auto") for d in frames}
    picked = list(picks_from_frames(part, names, frames, observed, how))
    return sorted(picked + shifted, key=lambda pick: names.index(pick.drawing))


def _rest_face(observed: npt.NDArray[np.float64], track: _Track) -> npt.NDArray[np.float64]:
    """The user at rest: the median of the first second of tracked frames.

    Training footage starts with the face at rest (docs: "look at the camera, relaxed,
    for a second, then make each expression"); the median of the whole clip would be
    whatever expression the clip shows most.
    """
    tracked = np.flatnonzero(track.tracked)[: max(3, round(track.fps))]
    return np.asarray(np.median(observed[tracked], axis=0), dtype=np.float64)


def _check_frame(track: _Track, frame: int, what: str) -> None:
    count = len(track.tracked)
    if not 0 <= frame < count:
        raise TrainingError(
            f"{what}: frame {frame} is out of range (the video has frames 0..{count - 1})"
        )
    if not track.tracked[frame]:
        near = np.flatnonzero(track.tracked)
        nearest = int(near[np.argmin(np.abs(near - frame))])
        raise TrainingError(
            f"{what}: the face was not tracked in frame {frame} "
            f"(the nearest tracked frame is {nearest})"
        )


def _evaluation(profile: TrainingProfile, artset: ArtSet) -> dict[str, object]:
    from inkface.receiver.training import apply_training

    trained = apply_training(artset, profile)
    report: dict[str, object] = {"artset": artset.name, "picks": {}, "leave_one_out": {}}
    for part in trained.drawn_parts:
        names = [d.name for d in part.drawings]
        held = evaluate(part.training_points, names)
        report["leave_one_out"][part.name] = [  # type: ignore[index]
            {
                "drawing": h.drawing,
                "error": h.error,
                "self_weight": h.self_weight,
                "weights": h.weights,
            }
            for h in held
        ]
    for pick in profile.picks:
        report["picks"].setdefault(pick.part, {})[pick.drawing] = {  # type: ignore[attr-defined]
            "frame": pick.frame,
            "how": pick.how,
            "training": [round(v, 4) for v in pick.training],
        }
    return report


def _print(report: dict[str, object], as_json: bool, output: str) -> None:
    if as_json:
        json.dump(report, sys.stdout, indent=1)
        sys.stdout.write("\n")
        return
    print(f"wrote training profile {output}")
    for part, picks in report["picks"].items():  # type: ignore[attr-defined]
        for drawing, pick in picks.items():
            where = "     -" if pick["frame"] is None else f"{pick['frame']:6d}"
            print(f"  {part:6s} {drawing:12s} frame {where} ({pick['how']})")
    print(
        "leave-one-out (error: how far the other drawings are from reproducing it, "
        "in standardised units):"
    )
    for part, rows in report["leave_one_out"].items():  # type: ignore[attr-defined]
        for row in rows:
            weights = ", ".join(f"{k} {v:.2f}" for k, v in row["weights"].items())
            print(f"  {part:6s} {row['drawing']:12s} error {row['error']:.3f}  <- {weights}")


# -- contact sheet ---------------------------------------------------------------------------

_CELL = 200


def _write_sheet(
    path: Path, artset: ArtSet, profile: TrainingProfile, video: str, track: _Track
) -> None:
    shown = [p for p in profile.picks if p.frame is not None]
    wanted = {p.frame for p in shown}
    frames: dict[int, npt.NDArray[np.uint8]] = {}
    with open_source(video) as source:
        for index, frame in enumerate(source):
            if index in wanted:
                frames[index] = frame
            if len(frames) == len(wanted):
                break
    rows = []
    for pick in shown:
        assert pick.frame is not None
        drawing = next(d for d in _part(artset, pick.part).drawings if d.name == pick.drawing)
        art = _fit(_over_white(drawing.image), _CELL)
        features = track.features[pick.frame]
        shot = _fit(_face_crop(_draw_features(frames[pick.frame], features), features), _CELL)
        label = np.full((28, 2 * _CELL, 3), 255, np.uint8)
        cv2.putText(
            label,
            f"{pick.part} {pick.drawing} <- frame {pick.frame} ({pick.how})",
            (6, 20),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.5,
            (40, 40, 40),
            1,
            cv2.LINE_AA,
        )
        rows.append(np.vstack([label, np.hstack([art, shot])]))
    columns = 3
    while len(rows) % columns:
        rows.append(np.full_like(rows[0], 255))
    sheet = np.vstack([np.hstack(rows[i : i + columns]) for i in range(0, len(rows), columns)])
    write_png(path, sheet[..., ::-1], what="contact sheet")  # BGR -> RGB


def _over_white(rgba: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    alpha = rgba[..., 3:4].astype(np.float32) / 255.0
    rgb = rgba[..., :3].astype(np.float32) * alpha + 255.0 * (1.0 - alpha)
    return cast(npt.NDArray[np.uint8], cv2.cvtColor(rgb.astype(np.uint8), cv2.COLOR_RGB2BGR))


def _fit(image: npt.NDArray[np.uint8], size: int) -> npt.NDArray[np.uint8]:
    height, width = image.shape[:2]
    scale = size / max(height, width)
    small = cv2.resize(
        image,
        (max(1, round(width * scale)), max(1, round(height * scale))),
        interpolation=cv2.INTER_AREA,
    )
    cell = np.full((size, size, 3), 255, np.uint8)
    y, x = (size - small.shape[0]) // 2, (size - small.shape[1]) // 2
    cell[y : y + small.shape[0], x : x + small.shape[1]] = small
    return cell


def _face_crop(frame: npt.NDArray[np.uint8], features: Features | None) -> npt.NDArray[np.uint8]:
    """The part of the frame around the tracked features (1 IPD of margin)."""
    if features is None:
        return frame
    points = np.array(
        [
            features.pupil_left,
            features.pupil_right,
            features.brow_left,
            features.brow_right,
            features.lip_lower,
            features.mouth_left,
            features.mouth_right,
        ]
    )
    ipd = float(np.hypot(*(features.pupil_left - features.pupil_right)))
    low = np.maximum(points.min(axis=0) - ipd, 0).astype(int)
    high = np.minimum(points.max(axis=0) + ipd, frame.shape[1::-1]).astype(int)
    return frame[low[1] : high[1], low[0] : high[0]]


def _draw_features(
    frame: npt.NDArray[np.uint8], features: Features | None
) -> npt.NDArray[np.uint8]:
    out = frame.copy()
    if features is None:
        return out
    radius = max(2, round(np.hypot(*(features.pupil_left - features.pupil_right)) / 25))
    points = [
        (features.pupil_left, (0, 200, 255)),
        (features.pupil_right, (0, 200, 255)),
        (features.mouth_left, (60, 60, 255)),
        (features.mouth_right, (60, 60, 255)),
        (features.lip_upper, (255, 80, 80)),
        (features.lip_lower, (255, 80, 80)),
        (features.brow_left, (80, 220, 80)),
        (features.brow_right, (80, 220, 80)),
        (features.eyelid_left_top, (255, 255, 0)),
        (features.eyelid_left_bottom, (255, 255, 0)),
        (features.eyelid_right_top, (255, 255, 0)),
        (features.eyelid_right_bottom, (255, 255, 0)),
    ]
    for point, colour in points:
        cv2.circle(
            out, (round(float(point[0])), round(float(point[1]))), radius, colour, -1, cv2.LINE_AA
        )
    return out
