"""The tracker from audio: voice in, mouth parameters out, causally, frame by frame.

This file knows how speech sounds relate to the mouth; it knows nothing about devices,
files, clocks or the network (``sender.audio_source`` brings the samples, the daemon the
time). Sans-IO: ``VoiceAnalyser.push(samples)`` takes any number of samples and returns
the frames they complete.

Method (all numpy, one FFT per frame): frame k (``[k / fps, (k + 1) / fps)``) is analysed
when its last sample arrives, from the ``window_s`` of audio ending there (a Hann window,
32 ms: the frame itself), so the algorithmic delay is one frame at most; the estimate is
the frame's own sound, with no look-ahead.

* **Features**: the energy in 12 bands, log-spaced from 100 Hz to 7 kHz, in dB relative
  to a running peak of the speaker's level (so the microphone's gain doesn't matter),
  clipped to the 50 dB below it and scaled to 0..1; for this frame and the one before,
  and the squares of this frame's. A vowel puts its energy in the formant bands (an
  open one higher: F1 rises as the jaw drops), a closure (m, b, p) and silence put none
  there, a nasal murmur lies low, a fricative (s, sh, f) high.
* **Opening** (upper + lower lip, IPD) is a linear function of those 37 numbers,
  ``OPENING_WEIGHTS``: ridge regression fitted on espeak-ng speech of 16 training
  sentences (two voices, three rates) against the phoneme-derived opening
  (``sender.visemes``); ``inkface bench lipsync --fit`` refits and prints them. The
  benchmark's sentences are not among the training ones.
* **Width** follows the spectral centroid of 800..3000 Hz (a proxy for the second
  formant): a high F2 is a spread vowel (ee, eh) and widens the mouth, a low F2 is a
  rounded one (oo, o) and narrows it, relative to the speaker's own running mean.
* The opening is split over the lips as the viseme table does (the lower lip, on the
  jaw, takes most of it), and a one-pole smoother opens and closes over ``attack_s`` /
  ``release_s``, the way lips move.
* The viseme class (Rhubarb's letters, ``sender.visemes``) is the target nearest the
  estimate, for display and diagnostics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from inkface.protocol import EYES_SLICE, MOUTH_SLICE, NEUTRAL, InkfaceError
from inkface.sender.visemes import VISEMES

__all__ = [
    "BAND_COUNT",
    "OPENING_WEIGHTS",
    "MouthFrame",
    "VoiceAnalyser",
    "VoiceConfig",
    "VoiceError",
    "analyse",
    "face_parameters",
]

FloatArray = npt.NDArray[np.float64]

BAND_COUNT = 12
BAND_EDGES_HZ = tuple(float(f) for f in np.geomspace(100.0, 7000.0, BAND_COUNT + 1))
FEATURE_RANGE_DB = 50.0
OPENING_WEIGHTS: FloatArray = np.array(
    [
        -0.0374, 0.0132, 0.0062, 0.0342, 0.0046, 0.1126, -0.0732, 0.0406, -0.0353, 0.0543,
        0.0799, 0.0114, -0.0567, -0.0015, 0.0008, 0.0291, 0.0048, 0.1034, -0.0213, 0.0048,
        -0.0264, 0.038, 0.0837, -0.0154, -0.0663, -0.0215, -0.0117, 0.0153, -0.0687, 0.0936,
        0.0407, 0.0754, -0.026, -0.0309, 0.0238, 0.0248, 0.2515,
    ]
)  # fmt: skip
"""Opening (IPD) = features . weights; features: 12 bands now, 12 the frame before, the
12 squared, 1 (``inkface bench lipsync --fit`` prints a refit)."""


class VoiceError(InkfaceError):
    """An analyser asked for something it cannot do (a bad rate)."""


@dataclass(frozen=True, slots=True)
class VoiceConfig:
    """How voice becomes mouth."""

    fps: float = 30.0
    """Output frames per second."""
    window_s: float = 0.032
    """Analysis window ending at each frame's end, seconds (at most one frame)."""
    peak_fall_db_s: float = 1.5
    """How fast the running peak forgets a loud moment, dB per second."""
    quietest_peak_db: float = -40.0
    """The running peak never falls below this (dB of full scale): silence stays silent."""
    attack_s: float = 0.04
    """Opening time constant, seconds."""
    release_s: float = 0.04
    """Closing time constant, seconds."""
    width_swing: float = 0.22
    """Width change (IPD) from the most rounded to the most spread sound, full opening."""
    weights: tuple[float, ...] | None = None
    """Opening weights (37 numbers) instead of ``OPENING_WEIGHTS``."""


@dataclass(frozen=True, slots=True, eq=False)
class MouthFrame:
    """One frame's estimate."""

    index: int
    """Frame number, 0 for ``[0, 1 / fps)``."""
    time_s: float
    """The frame's start, ``index / fps``, seconds from the first sample."""
    mouth: tuple[float, float, float]
    """Mouth width, upper lip, lower lip, IPD (the ten parameters' 7, 8, 9)."""
    opening: float
    """Upper + lower lip, IPD (smoothed)."""
    viseme: str
    """The nearest viseme letter (``sender.visemes.VISEMES``)."""
    features: FloatArray
    """The 37 numbers the opening was computed from (for fitting)."""


_CLOSED = VISEMES["A"]
_WIDE = VISEMES["D"]
_UPPER_SHARE = (_WIDE.upper - _CLOSED.upper) / (
    (_WIDE.upper + _WIDE.lower) - (_CLOSED.upper + _CLOSED.lower)
)
_CLOSED_OPENING = _CLOSED.upper + _CLOSED.lower
_REST_WIDTH = VISEMES["X"].width


class VoiceAnalyser:
    """Causal voice -> mouth for one stream of samples at ``sample_rate``."""

    def __init__(self, sample_rate: int, config: VoiceConfig | None = None) -> None:
        self.config = config or VoiceConfig()
        if not (sample_rate >= 8000 and math.isfinite(self.config.fps) and self.config.fps > 0):
            raise VoiceError(f"voice analysis needs >= 8000 samples/s, got {sample_rate}")
        weights = self.config.weights
        self._weights = OPENING_WEIGHTS if weights is None else np.asarray(weights, np.float64)
        if self._weights.shape != OPENING_WEIGHTS.shape:
            raise VoiceError(f"voice weights: {len(self._weights)} numbers, expected 37")
        self.sample_rate = int(sample_rate)
        self._window = max(64, int(round(self.config.window_s * sample_rate)))
        self._history = np.zeros(self._window, dtype=np.float64)
        self._received = 0
        self._next_frame = 0
        self._taper = np.hanning(self._window)
        freqs = np.fft.rfftfreq(self._window, 1.0 / sample_rate)
        self._band_of = np.digitize(freqs, BAND_EDGES_HZ) - 1  # -1 or 12: outside
        self._inside = (self._band_of >= 0) & (self._band_of < BAND_COUNT)
        self._width_band = (freqs >= 800) & (freqs < 3000)
        self._width_freqs = freqs[self._width_band]
        self._peak_db = self.config.quietest_peak_db
        self._previous = np.zeros(BAND_COUNT)
        self._centroid_mean = 1600.0
        self._opening = _CLOSED_OPENING
        self._width = _REST_WIDTH

    def frame_end(self, index: int) -> int:
        """The sample count at which frame ``index`` is complete."""
        return int(round((index + 1) * self.sample_rate / self.config.fps))

    def push(self, samples: npt.ArrayLike) -> list[MouthFrame]:
        """Take the next samples (mono, -1..1); the frames they complete, in order."""
        block = np.asarray(samples, dtype=np.float64).reshape(-1)
        frames: list[MouthFrame] = []
        position = 0
        while position < len(block):
            due = self.frame_end(self._next_frame) - self._received
            take = min(due, len(block) - position)
            self._remember(block[position : position + take])
            position += take
            if take == due:
                frames.append(self._analyse())
        return frames

    def _remember(self, piece: FloatArray) -> None:
        self._received += len(piece)
        if len(piece) >= self._window:
            self._history[:] = piece[-self._window :]
        elif len(piece):
            self._history = np.roll(self._history, -len(piece))
            self._history[-len(piece) :] = piece

    def _analyse(self) -> MouthFrame:
        index = self._next_frame
        self._next_frame += 1
        power = np.abs(np.fft.rfft(self._history * self._taper)) ** 2
        features = self._features(power)
        opening = max(_CLOSED_OPENING, float(features @ self._weights))
        width = _REST_WIDTH + self._spread_of(power[self._width_band], opening)
        self._smooth(opening, width)
        upper = _CLOSED.upper + _UPPER_SHARE * (self._opening - _CLOSED_OPENING)
        mouth = (self._width, upper, self._opening - upper)
        return MouthFrame(
            index, index / self.config.fps, mouth, self._opening, _nearest(mouth), features
        )

    def _features(self, power: FloatArray) -> FloatArray:
        """The 37 numbers: bands now (0..1 under the running peak), before, squared, 1."""
        bands = np.bincount(
            self._band_of[self._inside], weights=power[self._inside], minlength=BAND_COUNT
        )
        level_db = 10.0 * math.log10(float(power.sum()) + 1e-10)
        fall = self.config.peak_fall_db_s / self.config.fps
        self._peak_db = max(level_db, self._peak_db - fall, self.config.quietest_peak_db)
        relative = 10.0 * np.log10(bands + 1e-10) - self._peak_db
        now = np.clip(relative, -FEATURE_RANGE_DB, 0.0) / FEATURE_RANGE_DB + 1.0
        features = np.concatenate([now, self._previous, now**2, [1.0]])
        self._previous = now
        return features

    def _spread_of(self, band: FloatArray, opening: float) -> float:
        """Width change, IPD: + for a spread sound, - for a rounded one, 0 when closed."""
        total = float(band.sum())
        openness = min(1.0, max(0.0, (opening - _CLOSED_OPENING) / 0.3))
        if total <= 0 or openness <= 0.0:
            return 0.0
        centroid = float((band * self._width_freqs).sum() / total)
        self._centroid_mean += 0.02 * (centroid - self._centroid_mean)
        spread = math.tanh((centroid - self._centroid_mean) / 350.0)
        return 0.5 * self.config.width_swing * spread * openness

    def _smooth(self, opening: float, width: float) -> None:
        c = self.config
        tau = c.attack_s if opening >= self._opening else c.release_s
        alpha = 1.0 - math.exp(-1.0 / (c.fps * tau))
        self._opening += alpha * (opening - self._opening)
        self._width += alpha * (width - self._width)


_TARGETS = np.array([[v.width, v.upper, v.lower] for v in VISEMES.values()])
_LETTERS = tuple(VISEMES)


def _nearest(mouth: tuple[float, float, float]) -> str:
    distance = ((_TARGETS - np.array(mouth)) ** 2).sum(axis=1)
    return _LETTERS[int(np.argmin(distance))]


def analyse(
    samples: npt.ArrayLike, sample_rate: int, config: VoiceConfig | None = None
) -> list[MouthFrame]:
    """Every whole frame of ``samples`` through one ``VoiceAnalyser`` (offline use)."""
    analyser = VoiceAnalyser(sample_rate, config)
    return analyser.push(samples)


def face_parameters(mouth: npt.ArrayLike, eyelids: npt.ArrayLike | None = None) -> FloatArray:
    """(N, 10) parameters: the neutral face with ``mouth`` (N, 3) and, when given, both
    eyelids (N,) (a blink track); the pose and brows stay neutral."""
    rows = np.asarray(mouth, dtype=np.float64).reshape(-1, 3)
    face = np.tile(NEUTRAL, (len(rows), 1))
    face[:, MOUTH_SLICE] = rows
    if eyelids is not None:
        lids = np.asarray(eyelids, dtype=np.float64).reshape(-1)
        face[:, EYES_SLICE.start] = lids
        face[:, EYES_SLICE.start + 1] = lids
    return face
