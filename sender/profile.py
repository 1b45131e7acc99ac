"""The per-user calibration profile: the user's neutral face and observed ranges.

A profile is a small JSON file (UTF-8, written atomically)::

    {
      "format": "inkface-profile",
      "version": 1,
      "parameters": ["pupil_x", "pupil_y", "angle", "eyelid_left", ..., "lip_lower"],
      "neutral": [10 numbers],   # the user's face at rest, physical units (docs/protocol.md)
      "low":     [10 numbers],   # 1st percentile of what the tracker measured
      "high":    [10 numbers],   # 99th percentile
      "frames": 312,             # tracked frames it was computed from
      "source": "webcam 0"       # free text: where it was calibrated
    }

``neutral`` is the per-parameter median of the tracked frames of a calibration run, so
calibrate on footage where the face is at rest most of the time (a few seconds looking
at the camera, then the user's usual expressions). The tracker also takes its
open-eye reference (for blink detection) from ``neutral[3:5]``.

How a profile normalises raw tracked parameters (``Profile.normalise``), per index:

* 0, 1 (pupil position): shifted so the user's rest position maps to the protocol's
  NEUTRAL (0.5, 0.45), i.e. where the user sits in front of the camera is "centre".
* 2 (angle): the user's rest roll (a tilted camera) is subtracted.
* 3..9 (eyelids, brows, mouth): ``NEUTRAL + (raw - neutral) * gain``, piecewise linear:
  above neutral, ``gain = TYPICAL_SPAN_UP / (high - neutral)``; below it,
  ``TYPICAL_SPAN_DOWN / (neutral - low)``; each gain clipped to [0.5, 2], and 1 when the
  user's observed span is under 35% of the typical one (the calibration never showed that
  expression, so there is nothing to scale by). So the user's rest face becomes the
  protocol's neutral face and the user's extremes become typical extremes.

The raw measurement stays available (``Measurement.raw_parameters``). This file knows
parameter vectors and JSON; it knows nothing about video.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from inkface.protocol import (
    NEUTRAL,
    PARAM_COUNT,
    PARAMETERS,
    FileError,
    InkfaceError,
    read_input,
    write_atomic,
)

__all__ = [
    "Calibrator",
    "PROFILE_FORMAT",
    "PROFILE_VERSION",
    "TYPICAL_SPAN_DOWN",
    "TYPICAL_SPAN_UP",
    "Profile",
    "ProfileError",
    "RestLearner",
    "calibrate",
    "load_profile",
    "save_profile",
]

FloatArray = npt.NDArray[np.float64]

PROFILE_FORMAT = "inkface-profile"
PROFILE_VERSION = 1
MIN_CALIBRATION_FRAMES = 10

# How far a typical face moves each parameter from neutral (physical units), downward and
# upward: eyelids close fully and open ~0.06 IPD wider; brows lower 0.08 and rise 0.12;
# the mouth narrows/widens 0.2; the upper lip rises 0.2 in a snarl/smile; the jaw drops
# the lower lip ~0.55 IPD when the mouth is wide open.
TYPICAL_SPAN_DOWN = np.array([0.0, 0.0, 0.0, 0.11, 0.11, 0.08, 0.08, 0.2, 0.1, 0.1])
TYPICAL_SPAN_UP = np.array([0.0, 0.0, 0.0, 0.06, 0.06, 0.12, 0.12, 0.2, 0.2, 0.55])
_GAIN_LIMITS = (0.5, 2.0)
_MIN_SPAN_FRACTION = 0.35
_EXPRESSION = slice(3, PARAM_COUNT)


class ProfileError(InkfaceError):
    """A profile file is unreadable or invalid, or there is too little to calibrate on."""


def _vector(value: object, name: str, where: str) -> FloatArray:
    if not isinstance(value, list) or len(value) != PARAM_COUNT:
        raise ProfileError(f"{where}: field {name!r} must be a list of {PARAM_COUNT} numbers")
    if not all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value
    ):
        raise ProfileError(f"{where}: field {name!r} holds a value that is not a finite number")
    return np.array(value, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class Profile:
    """A user's calibration: ``neutral``, ``low``, ``high`` (10,) physical parameters."""

    neutral: FloatArray
    low: FloatArray
    high: FloatArray
    frames: int = 0
    source: str = ""
    _gains: tuple[FloatArray, FloatArray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("neutral", "low", "high"):
            array = np.array(getattr(self, name), dtype=np.float64)
            if array.shape != (PARAM_COUNT,) or not np.isfinite(array).all():
                raise ProfileError(
                    f"profile {name} must be {PARAM_COUNT} finite numbers, got {array!r}"
                )
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        if (self.low > self.high).any():
            bad = int(np.argmax(self.low > self.high))
            raise ProfileError(
                f"profile low > high for {PARAMETERS[bad].name}: {self.low[bad]} > {self.high[bad]}"
            )
        up_span = np.maximum(self.high - self.neutral, 0.0)
        down_span = np.maximum(self.neutral - self.low, 0.0)
        object.__setattr__(
            self, "_gains", (_gain(TYPICAL_SPAN_DOWN, down_span), _gain(TYPICAL_SPAN_UP, up_span))
        )

    @property
    def eye_open(self) -> tuple[float, float]:
        """The user's open eyelid distance (left, right), IPD."""
        return float(self.neutral[3]), float(self.neutral[4])

    def normalise(self, raw: npt.ArrayLike) -> FloatArray:
        """Raw physical parameters (..., 10) -> normalised physical parameters (see the
        module docstring). NaN stays NaN."""
        values = np.asarray(raw, dtype=np.float64)
        out = np.empty_like(values)
        out[..., 0:2] = values[..., 0:2] - self.neutral[0:2] + NEUTRAL[0:2]
        out[..., 2] = values[..., 2] - self.neutral[2]
        delta = values[..., _EXPRESSION] - self.neutral[_EXPRESSION]
        down, up = self._gains
        gain = np.where(delta >= 0, up[_EXPRESSION], down[_EXPRESSION])
        out[..., _EXPRESSION] = NEUTRAL[_EXPRESSION] + delta * gain
        return out

    def denormalise(self, values: npt.ArrayLike) -> FloatArray:
        """The inverse of ``normalise``: normalised parameters (..., 10) -> raw."""
        norm = np.asarray(values, dtype=np.float64)
        out = np.empty_like(norm)
        out[..., 0:2] = norm[..., 0:2] - NEUTRAL[0:2] + self.neutral[0:2]
        out[..., 2] = norm[..., 2] + self.neutral[2]
        delta = norm[..., _EXPRESSION] - NEUTRAL[_EXPRESSION]
        down, up = self._gains
        gain = np.where(delta >= 0, up[_EXPRESSION], down[_EXPRESSION])
        out[..., _EXPRESSION] = self.neutral[_EXPRESSION] + delta / gain
        return out

    def to_json(self) -> dict[str, object]:
        return {
            "format": PROFILE_FORMAT,
            "version": PROFILE_VERSION,
            "parameters": [p.name for p in PARAMETERS],
            "neutral": [round(float(v), 6) for v in self.neutral],
            "low": [round(float(v), 6) for v in self.low],
            "high": [round(float(v), 6) for v in self.high],
            "frames": int(self.frames),
            "source": self.source,
        }


def _gain(typical: FloatArray, observed: FloatArray) -> FloatArray:
    gain = np.ones(PARAM_COUNT)
    usable = (typical > 0) & (observed >= _MIN_SPAN_FRACTION * typical)
    gain[usable] = np.clip(typical[usable] / observed[usable], *_GAIN_LIMITS)
    return gain


def calibrate(
    raw_parameters: npt.ArrayLike, tracked: npt.ArrayLike | None = None, source: str = ""
) -> Profile:
    """A profile from raw tracked parameters (N, 10) of a calibration run; rows where
    ``tracked`` is False (or that hold NaN) are ignored. ProfileError with fewer than
    10 usable frames."""
    values = np.asarray(raw_parameters, dtype=np.float64).reshape(-1, PARAM_COUNT)
    usable = np.isfinite(values).all(axis=1)
    if tracked is not None:
        usable &= np.asarray(tracked, dtype=bool)
    values = values[usable]
    if len(values) < MIN_CALIBRATION_FRAMES:
        raise ProfileError(
            f"cannot calibrate on {len(values)} tracked frames; "
            f"at least {MIN_CALIBRATION_FRAMES} are needed"
        )
    neutral = np.median(values, axis=0)
    low = np.minimum(np.percentile(values, 1, axis=0), neutral)
    high = np.maximum(np.percentile(values, 99, axis=0), neutral)
    return Profile(neutral, low, high, frames=len(values), source=source)


class Calibrator:
    """Live calibration (a webcam): feed raw measurements as they come; ``profile()``
    once ``frames`` tracked frames have been seen (None before)."""

    def __init__(self, frames: int = 150, source: str = "") -> None:
        if frames < MIN_CALIBRATION_FRAMES:
            raise ValueError(f"a calibration needs at least {MIN_CALIBRATION_FRAMES} frames")
        self.frames = frames
        self.source = source
        self._rows: list[FloatArray] = []

    @property
    def done(self) -> bool:
        return len(self._rows) >= self.frames

    def add(self, raw: npt.ArrayLike, tracked: bool = True) -> Profile | None:
        """Add one frame's raw parameters; returns the profile when complete."""
        values = np.asarray(raw, dtype=np.float64)
        if (
            tracked
            and not self.done
            and values.shape == (PARAM_COUNT,)
            and np.isfinite(values).all()
        ):
            self._rows.append(values)
        return self.profile()

    def profile(self) -> Profile | None:
        return calibrate(np.array(self._rows), None, source=self.source) if self.done else None


_LIDS, _BROWS, _MOUTH = slice(3, 5), slice(5, 7), slice(7, PARAM_COUNT)


class RestLearner:
    """The user's rest brow height and eyelid opening, learnt online (issue 16): the
    median of the tracked frames so far (from ``first`` frames on) until ``warmup``
    frames are in, then, whenever the face has been still
    for ``window`` frames (brows, lids and mouth each moving less than ``still`` IPD), a
    step of ``rate`` toward that still face. Frames with an eye shut (a lid under half its
    rest) do not count. ``relative`` makes parameters relative to that rest: brows
    ``NEUTRAL + raw - rest``, eyelids ``raw * NEUTRAL / rest`` (gain within [0.5, 2]: a
    shut eye stays shut), so a face at rest gives the neutral cartoon."""

    def __init__(
        self,
        warmup: int = 45,
        window: int = 15,
        still: float = 0.02,
        rate: float = 0.05,
        first: int = 5,
    ) -> None:
        if not 1 <= first <= warmup or window < 2:
            raise ValueError("RestLearner needs 1 <= first <= warmup and window >= 2")
        self.warmup, self.window, self.still, self.rate = warmup, window, still, rate
        self.first = first
        self._first: list[FloatArray] = []
        self._recent: list[FloatArray] = []
        self._rest: FloatArray | None = None
        self._early: FloatArray | None = None  # the rest while warming up

    @property
    def rest(self) -> FloatArray | None:
        """(10,) the rest face learnt so far (eyelids and brows meaningful); None before
        ``first`` frames."""
        rest = self._rest if self._rest is not None else self._warmup_rest()
        return None if rest is None else rest.copy()

    def add(self, raw: npt.ArrayLike) -> None:
        """One tracked frame's raw parameters (10,)."""
        values = np.asarray(raw, dtype=np.float64)
        if values.shape != (PARAM_COUNT,) or not np.isfinite(values).all():
            return
        if self._rest is None:
            self._first.append(values)
            self._early = self._warmup_rest()
            if len(self._first) >= self.warmup:
                self._rest, self._first = self._early, []
            return
        if (values[_LIDS] < 0.5 * self._rest[_LIDS]).any():
            self._recent = []  # a blink breaks the stillness
            return
        self._recent = [*self._recent[-(self.window - 1) :], values]
        if len(self._recent) == self.window and self._is_still(np.array(self._recent)):
            self._rest += self.rate * (np.median(self._recent, axis=0) - self._rest)

    def relative(self, raw: npt.ArrayLike) -> FloatArray:
        """Raw parameters (..., 10) relative to the rest face (unchanged before it is
        learnt); NaN stays NaN."""
        values = np.array(raw, dtype=np.float64)
        rest = self._rest if self._rest is not None else self._early
        if rest is None:
            return values
        values[..., _BROWS] = NEUTRAL[_BROWS] + values[..., _BROWS] - rest[_BROWS]
        gain = np.clip(NEUTRAL[_LIDS] / np.maximum(rest[_LIDS], 1e-6), *_GAIN_LIMITS)
        values[..., _LIDS] = values[..., _LIDS] * gain
        return values

    def _warmup_rest(self) -> FloatArray | None:
        """The median of the warm-up frames so far, without those with an eye shut."""
        if len(self._first) < self.first:
            return None
        rows = np.array(self._first)
        lids = np.median(rows[:, _LIDS], axis=0)
        open_rows = rows[(rows[:, _LIDS] >= 0.5 * lids).all(axis=1)]
        return np.asarray(np.median(open_rows if len(open_rows) else rows, axis=0))

    def _is_still(self, rows: FloatArray) -> bool:
        spans = rows.max(axis=0) - rows.min(axis=0)
        return bool(
            (spans[_BROWS] < self.still).all()
            and (spans[_LIDS] < self.still).all()
            and (spans[_MOUTH] < 2.0 * self.still).all()
        )


def load_profile(path: str | os.PathLike[str]) -> Profile:
    """Read a profile file; ProfileError naming the file and field for anything invalid."""
    where = str(path)
    try:
        text = read_input(path, "profile").decode("utf-8")
    except FileError as error:  # one message for a bad path everywhere, as a ProfileError
        raise ProfileError(str(error)) from None
    except UnicodeDecodeError:
        raise ProfileError(f"{where}: not a UTF-8 text file") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise ProfileError(f"{where}: not JSON ({error.msg} at line {error.lineno})") from None
    if not isinstance(data, dict) or data.get("format") != PROFILE_FORMAT:
        raise ProfileError(
            f"{where}: not an inkface profile (field 'format' must be {PROFILE_FORMAT!r})"
        )
    version = data.get("version")
    if version != PROFILE_VERSION:
        raise ProfileError(
            f"{where}: profile version {version!r} is not supported "
            f"(this program reads {PROFILE_VERSION})"
        )
    names = data.get("parameters", [p.name for p in PARAMETERS])
    if names != [p.name for p in PARAMETERS]:
        raise ProfileError(
            f"{where}: field 'parameters' lists {names!r}, "
            "expected the ten protocol parameters in order"
        )
    frames = data.get("frames", 0)
    if not isinstance(frames, int) or isinstance(frames, bool) or frames < 0:
        raise ProfileError(
            f"{where}: field 'frames' must be a non-negative integer, got {frames!r}"
        )
    source = data.get("source", "")
    if not isinstance(source, str):
        raise ProfileError(f"{where}: field 'source' must be a string")
    try:
        return Profile(
            _vector(data.get("neutral"), "neutral", where),
            _vector(data.get("low"), "low", where),
            _vector(data.get("high"), "high", where),
            frames=frames,
            source=source,
        )
    except ProfileError as error:
        message = str(error)
        raise ProfileError(
            message if message.startswith(where) else f"{where}: {message}"
        ) from None


def save_profile(path: str | os.PathLike[str], profile: Profile) -> None:
    """Write ``profile`` to ``path`` atomically (a temporary file in the same folder, then
    a rename), so a reader never sees half a profile."""
    text = json.dumps(profile.to_json(), indent=2) + "\n"
    write_atomic(path, text.encode("utf-8"), "profile")
