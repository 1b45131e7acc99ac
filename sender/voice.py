"""The tracker from audio: voice in, mouth parameters out, causally, frame by frame.

This file knows how speech sounds relate to the mouth; it knows nothing about devices,
files, clocks or the network (``sender.audio_source`` brings the samples, the daemon the
time). Sans-IO: ``VoiceAnalyser.push(samples)`` takes any number of samples and returns
the frames they complete.

Method (all numpy, two FFTs per frame): frame k (``[k / fps, (k + 1) / fps)``) is
analysed when its last sample arrives, from two Hann windows of ``window_s`` (32 ms):
one ending at the frame's end, one half a frame earlier. Nothing after the frame's last
sample is used, so the algorithmic delay is one frame at most, with no look-ahead.

* **Features** (a log-mel front end): each window's power in ``MEL_BANDS`` (20)
  triangular mel bands from 80 Hz to 7.6 kHz, in dB relative to a running peak of the
  speaker's level (so the microphone's gain doesn't matter), clipped to the 50 dB below
  it and scaled to 0..1; the frame's overall level on the same scale; its spectral flux
  (how much the bands rose from the earlier window to the later); the previous frame's
  two windows of bands; the squares of all of these; and 1 (``FEATURE_COUNT``, 165). A
  vowel puts its energy in the formant bands (an open one higher: F1 rises as the jaw
  drops), a closure (m, b, p) and silence put none there, a nasal murmur lies low, a
  fricative (s, sh, f) high; the two windows see a closure or a release inside the frame.
* **Opening** (upper + lower lip, IPD) is a linear function of those numbers,
  ``OPENING_WEIGHTS``: ridge regression (lambda 1) fitted on espeak-ng speech of
  ``inkface.bench.lipsync.TRAINING_SENTENCES`` (64 sentences, each twice: six voices,
  five rates) against the phoneme-derived opening (``sender.visemes``); ``inkface bench
  lipsync --fit`` refits and prints them. The benchmark's sentences are not among them.
* **Width** follows the spectral centroid of 800..3000 Hz (a proxy for the second
  formant): a high F2 is a spread vowel (ee, eh) and widens the mouth, a low F2 is a
  rounded one (oo, o) and narrows it, relative to the speaker's own running mean.
* The opening is split over the lips as the viseme table does (the lower lip, on the
  jaw, takes most of it), and a one-pole smoother opens and closes over ``attack_s`` /
  ``release_s`` (20 ms, a causal smoothing well inside the frame budget).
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
    "FEATURE_COUNT",
    "MEL_BANDS",
    "OPENING_WEIGHTS",
    "MouthFrame",
    "VoiceAnalyser",
    "VoiceConfig",
    "VoiceError",
    "analyse",
    "face_parameters",
]

FloatArray = npt.NDArray[np.float64]

MEL_BANDS = 20
MEL_RANGE_HZ = (80.0, 7600.0)
SUB_WINDOWS = 2
"""Windows per frame: one ending at the frame's end, one half a frame before."""
FEATURE_RANGE_DB = 50.0
_NOW_COUNT = SUB_WINDOWS * MEL_BANDS
_BASE_COUNT = _NOW_COUNT + 2 + _NOW_COUNT  # bands now, level, flux, bands before
FEATURE_COUNT = 2 * _BASE_COUNT + 1
"""Numbers per frame the opening is computed from: the base ones, their squares, 1."""
OPENING_WEIGHTS: FloatArray = np.array(
    [
        0.0421, -0.1775, 0.0266, 0.0432, 0.1822, -0.0683, -0.1215, -0.0426, 0.0613,
        -0.0495, 0.0546, -0.0705, 0.1244, -0.0565, 0.1899, 0.0062, -0.1071, 0.2559,
        -0.1439, 0.0585, 0.1361, -0.1626, 0.0276, -0.0019, 0.0824, -0.0465, -0.0337,
        0.0262, 0.0322, -0.0517, -0.0382, -0.0325, 0.0918, -0.1495, 0.1693, -0.0323,
        -0.0457, 0.1577, -0.1177, 0.0062, 0.0295, 0.0376, 0.0535, -0.0582, 0.0289,
        0.0477, 0.0530, -0.0391, -0.0710, 0.0239, 0.0479, -0.0294, 0.0219, -0.0435,
        0.0399, -0.0739, 0.1833, 0.0375, -0.0211, 0.1266, -0.0729, -0.0123, 0.1123,
        -0.1412, -0.0350, 0.0992, 0.0260, -0.1285, 0.0457, 0.0044, -0.0022, -0.0559,
        0.0144, -0.0062, 0.1040, -0.1193, 0.0869, 0.0316, -0.0120, 0.0646, -0.0152,
        -0.0157, -0.0578, 0.1210, 0.0385, -0.1187, 0.0128, 0.1531, 0.1277, -0.0101,
        0.1113, 0.0132, -0.0219, 0.0424, -0.0384, -0.0259, -0.1862, -0.0383, -0.0780,
        0.0370, 0.2165, -0.1445, -0.1481, 0.1065, 0.0092, -0.0241, -0.0813, 0.0858,
        0.1174, -0.0718, 0.0407, 0.0508, 0.1394, 0.0718, -0.1075, 0.1087, -0.0952,
        -0.0754, -0.0415, -0.0384, 0.2276, -0.1021, -0.0258, -0.1797, -0.1046, 0.0482,
        0.0001, -0.0730, 0.0127, 0.0376, 0.0234, -0.0423, -0.0020, -0.0259, -0.0200,
        0.0042, -0.0180, 0.0686, -0.1880, -0.0672, -0.0366, -0.0712, 0.0917, -0.0593,
        -0.1111, 0.1491, -0.0193, -0.0585, 0.0148, 0.1481, 0.0492, -0.1249, 0.1003,
        0.0851, 0.0321, 0.0036, -0.1265, 0.1927, -0.0876, -0.1345, 0.0378, -0.1125,
        0.1595, -0.0006, 0.2556,
    ]
)  # fmt: skip
"""Opening (IPD) = features . weights (``inkface bench lipsync --fit`` prints a refit)."""


class VoiceError(InkfaceError):
    """An analyser asked for something it cannot do (a bad rate)."""


@dataclass(frozen=True, slots=True)
class VoiceConfig:
    """How voice becomes mouth."""

    fps: float = 30.0
    """Output frames per second."""
    window_s: float = 0.032
    """Each analysis window, seconds (the later one ends at the frame's end)."""
    peak_fall_db_s: float = 1.5
    """How fast the running peak forgets a loud moment, dB per second."""
    quietest_peak_db: float = -40.0
    """The running peak never falls below this (dB of full scale): silence stays silent."""
    attack_s: float = 0.02
    """Opening time constant, seconds."""
    release_s: float = 0.02
    """Closing time constant, seconds."""
    width_swing: float = 0.22
    """Width change (IPD) from the most rounded to the most spread sound, full opening."""
    weights: tuple[float, ...] | None = None
    """Opening weights (``FEATURE_COUNT`` numbers) instead of ``OPENING_WEIGHTS``."""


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
    """The ``FEATURE_COUNT`` numbers the opening was computed from (for fitting)."""
    level: float = 0.0
    """The frame's loudness, 0..1: 1 at the speaker's running peak, 0 at 50 dB under it."""


_CLOSED = VISEMES["A"]
_WIDE = VISEMES["D"]
_UPPER_SHARE = (_WIDE.upper - _CLOSED.upper) / (
    (_WIDE.upper + _WIDE.lower) - (_CLOSED.upper + _CLOSED.lower)
)
_CLOSED_OPENING = _CLOSED.upper + _CLOSED.lower
_REST_WIDTH = VISEMES["X"].width


def mel_filters(window: int, sample_rate: int) -> FloatArray:
    """(MEL_BANDS, window // 2 + 1) triangular mel filters over an rfft's bins."""
    low, high = (min(f, sample_rate / 2) for f in MEL_RANGE_HZ)
    mels = np.linspace(_mel(low), _mel(high), MEL_BANDS + 2)
    corners = 700.0 * (10.0 ** (mels / 2595.0) - 1.0)
    freqs = np.fft.rfftfreq(window, 1.0 / sample_rate)
    rising = (freqs[None, :] - corners[:-2, None]) / (corners[1:-1] - corners[:-2])[:, None]
    falling = (corners[2:, None] - freqs[None, :]) / (corners[2:] - corners[1:-1])[:, None]
    return np.asarray(np.clip(np.minimum(rising, falling), 0.0, None), dtype=np.float64)


def _mel(hz: float) -> float:
    return 2595.0 * math.log10(1.0 + hz / 700.0)


class VoiceAnalyser:
    """Causal voice -> mouth for one stream of samples at ``sample_rate``."""

    def __init__(self, sample_rate: int, config: VoiceConfig | None = None) -> None:
        self.config = config or VoiceConfig()
        if not (sample_rate >= 8000 and math.isfinite(self.config.fps) and self.config.fps > 0):
            raise VoiceError(f"voice analysis needs >= 8000 samples/s, got {sample_rate}")
        weights = self.config.weights
        self._weights = OPENING_WEIGHTS if weights is None else np.asarray(weights, np.float64)
        if self._weights.shape != OPENING_WEIGHTS.shape:
            raise VoiceError(
                f"voice weights: {len(self._weights)} numbers, expected {FEATURE_COUNT}"
            )
        self.sample_rate = int(sample_rate)
        self._window = max(64, int(round(self.config.window_s * sample_rate)))
        self._step = int(round(sample_rate / self.config.fps / SUB_WINDOWS))
        self._history = np.zeros(self._window + (SUB_WINDOWS - 1) * self._step)
        self._received = 0
        self._next_frame = 0
        self._taper = np.hanning(self._window)
        self._mel = mel_filters(self._window, sample_rate)
        freqs = np.fft.rfftfreq(self._window, 1.0 / sample_rate)
        self._width_band = (freqs >= 800) & (freqs < 3000)
        self._width_freqs = freqs[self._width_band]
        self._peak_db = self.config.quietest_peak_db
        self._previous = np.zeros(_NOW_COUNT)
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
        size = len(self._history)
        if len(piece) >= size:
            self._history[:] = piece[-size:]
        elif len(piece):
            self._history[: -len(piece)] = self._history[len(piece) :].copy()
            self._history[-len(piece) :] = piece

    def _spectra(self) -> list[FloatArray]:
        """Power spectra of the windows, the latest (ending at the frame's end) first."""
        spectra = []
        for window in range(SUB_WINDOWS):
            end = len(self._history) - window * self._step
            piece = self._history[end - self._window : end]
            spectra.append(np.abs(np.fft.rfft(piece * self._taper)) ** 2)
        return spectra

    def _analyse(self) -> MouthFrame:
        index = self._next_frame
        self._next_frame += 1
        spectra = self._spectra()
        features = self._features(spectra)
        opening = max(_CLOSED_OPENING, float(features @ self._weights))
        width = _REST_WIDTH + self._spread_of(spectra[0][self._width_band], opening)
        self._smooth(opening, width)
        upper = _CLOSED.upper + _UPPER_SHARE * (self._opening - _CLOSED_OPENING)
        mouth = (self._width, upper, self._opening - upper)
        return MouthFrame(
            index,
            index / self.config.fps,
            mouth,
            self._opening,
            _nearest(mouth),
            features,
            level=float(features[_NOW_COUNT]),
        )

    def _features(self, spectra: list[FloatArray]) -> FloatArray:
        """Mel bands now (0..1 under the running peak), level, flux, bands before;
        the squares of those; 1."""
        level_db = 10.0 * math.log10(float(spectra[0].sum()) + 1e-10)
        fall = self.config.peak_fall_db_s / self.config.fps
        self._peak_db = max(level_db, self._peak_db - fall, self.config.quietest_peak_db)
        bands = [self._scaled(10.0 * np.log10(self._mel @ p + 1e-10)) for p in spectra]
        now = np.concatenate(bands)
        level = float(self._scaled(np.array([level_db]))[0])
        flux = float(np.clip(bands[0] - bands[-1], 0.0, None).sum()) / MEL_BANDS
        base = np.concatenate([now, [level, flux], self._previous])
        self._previous = now
        return np.concatenate([base, base**2, [1.0]])

    def _scaled(self, db: FloatArray) -> FloatArray:
        """dB -> 0..1: the running peak is 1, ``FEATURE_RANGE_DB`` under it and below 0."""
        relative = db - self._peak_db
        return np.asarray(
            np.clip(relative, -FEATURE_RANGE_DB, 0.0) / FEATURE_RANGE_DB + 1.0, dtype=np.float64
        )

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
