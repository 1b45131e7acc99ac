"""Per-user training: which of the user's own frames stands for each drawing.

This file knows the training profile format, how to propose frames that span a user's
tracked parameter space, how to apply a profile to an art set and how to evaluate it;
it knows nothing about video or tracking (``sender/cmd_train.py`` does that).

The paper's one-time training step (Buck et al. 2000, Section 3.1): for each drawing,
the user picks the frame of their sample footage that shows the matching expression;
the tracked parameters at that frame become the drawing's training point *for this
user*, so two users with different faces drive the same drawings correctly.

Profile file (JSON, UTF-8, written atomically)::

    {"format": "inkface-training", "version": 1,
     "artset": "ink", "source": "me.mp4", "fps": 30.0,
     "picks": [{"part": "mouths", "drawing": "smile", "frame": 112,
                "training": [0.97, 0.02, 0.21], "how": "auto"}, ...]}

``training`` is in the physical units of docs/protocol.md (mouths k = 3, eyes k = 4,
eye_left / eye_right k = 2: a set with separate eye drawings); ``part`` is a drawn part
of the set (``ArtSet.drawn_parts``): a split set's picks are for its ``eyes`` (k = 4) and
are split for its two halves as its drawings are (``receiver.artset.split_eyes``);
``how`` is "pick" (named by the user), "auto" (proposed by ``propose_frames``) or
"shifted" (the footage never shows that expression: the default point moved to the
user's rest face, ``shifted_default``; ``frame`` is null).
Drawings without a pick keep the art set's default training point.
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from inkface.protocol import NEUTRAL, InkfaceError, write_atomic
from inkface.receiver.artset import PART_INDICES, ArtSet, Part
from inkface.receiver.mapping import PartMapping

__all__ = [
    "FORMAT",
    "VERSION",
    "TrainingError",
    "TrainingPick",
    "TrainingProfile",
    "shifted_default",
    "apply_training",
    "evaluate",
    "load_training",
    "part_name",
    "propose_frames",
    "save_training",
]

logger = logging.getLogger(__name__)

FORMAT = "inkface-training"
VERSION = 1
PartName = Literal["eyes", "eye_left", "eye_right", "mouths"]
How = Literal["pick", "auto", "shifted"]
_ALIASES: dict[str, PartName] = {
    "eye": "eyes",
    "eyes": "eyes",
    "mouth": "mouths",
    "mouths": "mouths",
    "eye_left": "eye_left",
    "left_eye": "eye_left",
    "eye_right": "eye_right",
    "right_eye": "eye_right",
}


class TrainingError(InkfaceError):
    """A training profile, pick or video frame was unusable (one-line message)."""


@dataclass(frozen=True, slots=True)
class TrainingPick:
    """One drawing's training point taken from one frame of the user's footage."""

    part: PartName
    drawing: str
    frame: int | None
    training: tuple[float, ...]
    how: How = "pick"


@dataclass(frozen=True, slots=True)
class TrainingProfile:
    artset: str
    source: str
    fps: float
    picks: tuple[TrainingPick, ...]

    def for_part(self, part: PartName) -> dict[str, TrainingPick]:
        return {p.drawing: p for p in self.picks if p.part == part}


def part_name(word: str) -> PartName:
    """'mouth'/'mouths'/'eye'/'eyes' -> the art set's part name."""
    try:
        return _ALIASES[word.strip().lower()]
    except KeyError:
        raise TrainingError(
            f"unknown part {word!r}; use 'mouth' or 'eyes' (or 'eye_left' / 'eye_right' "
            "for a set with separate eye drawings)"
        ) from None


# -- file --------------------------------------------------------------------------------


def save_training(path: str | os.PathLike[str], profile: TrainingProfile) -> None:
    """Write the profile as JSON, atomically (temp file in the same folder + rename)."""
    document = {
        "format": FORMAT,
        "version": VERSION,
        "artset": profile.artset,
        "source": profile.source,
        "fps": profile.fps,
        "picks": [
            {
                "part": p.part,
                "drawing": p.drawing,
                "frame": p.frame,
                "training": [round(v, 6) for v in p.training],
                "how": p.how,
            }
            for p in profile.picks
        ],
    }
    text = json.dumps(document, indent=1) + "\n"
    write_atomic(path, text.encode("utf-8"), "training profile")


def load_training(path: str | os.PathLike[str]) -> TrainingProfile:
    """Read a profile written by ``save_training``; TrainingError names what is wrong."""
    where = str(path)
    try:
        document = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise TrainingError(f"{where}: no such training profile") from None
    except IsADirectoryError:
        raise TrainingError(f"{where}: is a folder, not a training profile") from None
    except UnicodeDecodeError:
        raise TrainingError(f"{where}: not a readable training profile (not UTF-8 text)") from None
    except (OSError, json.JSONDecodeError) as error:
        raise TrainingError(f"{where}: not a readable training profile ({error})") from None
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        raise TrainingError(f'{where}: not an inkface training profile (no "format": "{FORMAT}")')
    if document.get("version") != VERSION:
        raise TrainingError(
            f"{where}: training profile version {document.get('version')!r}, "
            f"this inkface reads version {VERSION}"
        )
    try:
        picks = tuple(_pick(entry) for entry in document["picks"])
        return TrainingProfile(
            str(document["artset"]),
            str(document.get("source", "")),
            float(document.get("fps", 0.0)),
            picks,
        )
    except TrainingError as error:
        raise TrainingError(f"{where}: {error}") from None
    except (KeyError, TypeError, ValueError) as error:
        raise TrainingError(f"{where}: malformed training profile ({error})") from None


def _pick(entry: Mapping[str, Any]) -> TrainingPick:
    training = tuple(float(v) for v in entry["training"])
    if not all(math.isfinite(v) for v in training):
        raise ValueError(f"non-finite training point for {entry['drawing']!r}")
    how = entry.get("how", "pick")
    if how not in ("pick", "auto", "shifted"):
        raise ValueError(f"'how' is {how!r}, expected 'pick', 'auto' or 'shifted'")
    frame = None if entry["frame"] is None else int(entry["frame"])
    return TrainingPick(part_name(str(entry["part"])), str(entry["drawing"]), frame, training, how)


# -- applying ----------------------------------------------------------------------------


def apply_training(artset: ArtSet, profile: TrainingProfile) -> ArtSet:
    """The art set with each picked drawing's training point replaced by the user's.

    The mapping of every part is rebuilt; drawings without a pick keep their default.
    A pick naming a drawing the set doesn't have, or of the wrong length, is an error.
    """
    if profile.artset != artset.name:
        logger.warning(
            "training profile was made for art set %r, applying it to %r",
            profile.artset,
            artset.name,
        )
    drawn = {p.name: p for p in artset.drawn_parts}
    stray = sorted({p.part for p in profile.picks} - set(drawn))
    if stray:
        raise TrainingError(
            f"training profile has picks for part(s) {', '.join(stray)} that art set "
            f"{artset.name!r} does not draw (it draws {', '.join(drawn)})"
        )
    changed = {}
    for name, part in drawn.items():
        trained = _trained_part(part, profile.for_part(part_name(name)))
        if trained is not part:
            changed[name] = trained
    return artset.with_drawn_parts(changed) if changed else artset


def _trained_part(part: Part, picks: dict[str, TrainingPick]) -> Part:
    names = [d.name for d in part.drawings]
    unknown = sorted(set(picks) - set(names))
    if unknown:
        raise TrainingError(
            f"training profile names {part.name} drawing(s) {', '.join(map(repr, unknown))} "
            f"that the art set lacks (it has {', '.join(names)})"
        )
    if not picks:
        return part
    drawings = []
    for drawing in part.drawings:
        pick = picks.get(drawing.name)
        if pick is not None and len(pick.training) != drawing.training.size:
            raise TrainingError(
                f"training point for {part.name} {drawing.name!r} has "
                f"{len(pick.training)} values, expected {drawing.training.size}"
            )
        point = drawing.training if pick is None else np.array(pick.training, dtype=np.float64)
        drawings.append(replace(drawing, training=point))
    mapping = PartMapping(np.stack([d.training for d in drawings]), tuple(names))
    return replace(part, drawings=tuple(drawings), mapping=mapping)


# -- proposing frames ----------------------------------------------------------------------


def propose_frames(
    defaults: npt.ArrayLike,
    observed: npt.ArrayLike,
    tracked: npt.ArrayLike,
    neutral: npt.ArrayLike,
    fixed: Mapping[int, int] | None = None,
    rest: npt.ArrayLike | None = None,
) -> dict[int, int]:
    """Frames of the user's footage that stand for each drawing: {drawing: frame}.

    defaults: (D, k) the drawings' default training points; observed: (N, k) the
    user's tracked part parameters per frame; tracked: (N,) bool; neutral: (k,) the
    generic neutral face (``protocol.NEUTRAL`` sliced). ``fixed`` holds drawings whose
    frame the user already chose (they keep it, and their frames aren't reused).
    ``rest``: (k,) the user's face at rest (e.g. the median of the footage's first
    second, or a calibration profile's neutral); default: the median of all frames.

    Each drawing stands for a displacement from the generic neutral face, each frame
    for a displacement from the user's rest face; both are measured per axis in units
    of the art set's largest excursion on that axis. An optimal one-to-one assignment
    (Hungarian) gives every free drawing a distinct frame; a drawing keeps its frame
    only when that frame is nearer to it than to any other drawing, so an expression
    the footage never shows is left out (see ``shifted_default``) rather than given
    the least-bad frame.
    """
    points = np.asarray(defaults, dtype=np.float64)
    values = np.asarray(observed, dtype=np.float64)
    generic = np.asarray(neutral, dtype=np.float64)
    usable = np.flatnonzero(np.asarray(tracked, dtype=bool) & np.isfinite(values).all(axis=1))
    fixed = dict(fixed or {})
    usable = np.setdiff1d(usable, np.fromiter(fixed.values(), dtype=np.int64, count=len(fixed)))
    free = [d for d in range(points.shape[0]) if d not in fixed]
    if not free or usable.size == 0:
        return fixed
    centre = np.median(values[usable], axis=0) if rest is None else np.asarray(rest, np.float64)
    excursion = np.maximum(np.abs(points - generic).max(axis=0), 1e-3)
    drawing_unit = (points - generic) / excursion
    frame_unit = (values[usable] - centre) / excursion
    distance = np.linalg.norm(drawing_unit[:, None, :] - frame_unit[None, :, :], axis=2)
    nearest = distance.argmin(axis=0)
    from scipy.optimize import linear_sum_assignment

    rows, cols = linear_sum_assignment(distance[free])
    chosen = {
        free[r]: int(usable[c]) for r, c in zip(rows, cols, strict=True) if nearest[c] == free[r]
    }
    return {**fixed, **chosen}


def shifted_default(
    default: npt.ArrayLike, neutral: npt.ArrayLike, rest: npt.ArrayLike
) -> npt.NDArray[np.float64]:
    """A drawing's default point moved from the generic neutral face to the user's rest
    face (the same displacement, no rescaling): for drawings the footage doesn't show."""
    return np.asarray(
        np.asarray(default, np.float64) - np.asarray(neutral, np.float64) + np.asarray(rest),
        dtype=np.float64,
    )


# -- evaluation ----------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class HeldOut:
    """Leave-one-out result for one drawing.

    weights: the remaining drawings' blend weights at the held-out training point
    (name -> weight); error: distance from the held-out point to the blend of the
    remaining points, in units of the part's standardised training spread (0 = the
    others reproduce it exactly; large = the drawing is essential, outside the rest).
    self_weight: the drawing's own weight at its training point with the full mapping
    (1.0 unless the set is degenerate).
    """

    drawing: str
    weights: dict[str, float]
    error: float
    self_weight: float


def evaluate(points: npt.ArrayLike, names: Sequence[str]) -> list[HeldOut]:
    """Leave-one-out over a part's training pairs (see ``HeldOut``)."""
    train = np.asarray(points, dtype=np.float64)
    full = PartMapping(train, tuple(names), log_warnings=False)
    results = []
    for held in range(train.shape[0]):
        rest = [d for d in range(train.shape[0]) if d != held]
        mapping = PartMapping(train[rest], tuple(names[d] for d in rest), log_warnings=False)
        dense = mapping.blend(train[held]).dense(len(rest))
        rebuilt = dense @ train[rest]
        error = float(np.linalg.norm((rebuilt - train[held]) / full.scale))
        weights = {
            names[d]: round(float(w), 4) for d, w in zip(rest, dense, strict=True) if w > 1e-6
        }
        own = float(full.blend(train[held]).dense(train.shape[0])[held])
        results.append(HeldOut(names[held], weights, round(error, 4), round(own, 4)))
    return results


def neutral_for(part: PartName) -> npt.NDArray[np.float64]:
    """The generic neutral face's values for one part."""
    return NEUTRAL[list(PART_INDICES[part])].copy()


def picks_from_frames(
    part: PartName,
    names: Sequence[str],
    frames: Mapping[int, int],
    observed: npt.ArrayLike,
    how: Mapping[int, How],
) -> Iterable[TrainingPick]:
    """TrainingPick per drawing index in ``frames`` (training = observed[frame])."""
    values = np.asarray(observed, dtype=np.float64)
    for drawing, frame in sorted(frames.items()):
        yield TrainingPick(
            part,
            names[drawing],
            frame,
            tuple(float(v) for v in values[frame]),
            how.get(drawing, "auto"),
        )
