"""The tracker from audio: voice in, mouth parameters out, causally, frame by frame.

This file knows how speech sounds relate to the mouth; it knows nothing about devices,
files, clocks or the network (``sender.audio_source`` brings the samples, the daemon the
time). Sans-IO: ``VoiceAnalyser.push(samples)`` takes any number of samples and returns
the frames they complete.

Method (all numpy, one FFT per frame): frame k (``[k / fps, (k + 1) / fps)``) is analysed
when its last sample arrives, from the ``window_s`` of audio ending there (a Hann window,
32 ms: the frame itself), so the algorithmic delay is one frame at most; the estimate is
the frame's own sound, with no look-ahead.

* **Opening** follows the energy in 300..3000 Hz, where the first two formants of voiced
  speech lie: a vowel puts its energy there, a closure (m, b, p) and silence do not, and
  a nasal murmur (m, n) lies lower. The level in dB is placed between a noise floor
  that follows the quietest frames and a peak that follows the loudest (both adapt: the
  gain of the microphone doesn't matter), then shaped and mapped onto the lips: the lower
  lip takes most of the opening, as the jaw does. Strong hiss above 3.5 kHz (s, sh, f)
  holds the mouth nearer closed: teeth together.
* **Width** follows the spectral centroid of 800..3000 Hz (a proxy for the second
  formant): a high F2 is a spread vowel (ee, eh) and widens the mouth, a low F2 is a
  rounded one (oo, o) and narrows it, relative to the speaker's own running mean.
* A one-pole smoother opens quickly and closes a little slower (attack ``attack_s``,
  release ``release_s``), the way lips move.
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
    "MouthFrame",
    "VoiceAnalyser",
    "VoiceConfig",
    "VoiceError",
    "analyse",
    "face_parameters",
]

FloatArray = npt.NDArray[np.float64]


class VoiceError(InkfaceError):
    """An analyser asked for something it cannot do (a bad rate)."""


@dataclass(frozen=True, slots=True)
class VoiceConfig:
    """How voice becomes mouth."""

    fps: float = 30.0
    """Output frames per second."""
    window_s: float = 0.032
    """Analysis window ending at each frame's end, seconds (at most one frame)."""
    floor_rise_db_s: float = 2.0
    """How fast the noise floor creeps up to a louder background, dB per second."""
    peak_fall_db_s: float = 1.5
    """How fast the peak level forgets a loud moment, dB per second."""
    absolute_floor_db: float = -65.0
    """Never treat sound quieter than this as speech (dB of full scale)."""
    range_db: float = 30.0
    """Speech dynamic range assumed above the floor before the peak has been learnt, dB."""
    gate_db: float = 6.0
    """A frame is silent (mouth at rest) unless this far above the noise floor, dB."""
    attack_s: float = 0.012
    """Opening time constant, seconds."""
    release_s: float = 0.03
    """Closing time constant, seconds."""
    closed: tuple[float, float, float] = (0.82, 0.10, 0.08)
    """Width, upper lip, lower lip (IPD) of the closed mouth."""
    open_upper: float = 0.10
    """Upper-lip rise at full opening, IPD."""
    open_lower: float = 0.52
    """Lower-lip drop at full opening, IPD."""
    width_swing: float = 0.22
    """Width change (IPD) from the most rounded to the most spread sound, full opening."""


@dataclass(frozen=True, slots=True)
class MouthFrame:
    """One frame's estimate."""

    index: int
    """Frame number, 0 for ``[0, 1 / fps)``."""
    time_s: float
    """The frame's start, ``index / fps``, seconds from the first sample."""
    mouth: tuple[float, float, float]
    """Mouth width, upper lip, lower lip, IPD (the ten parameters' 7, 8, 9)."""
    opening: float
    """0 (closed) .. 1 (wide open), before the mapping onto the lips."""
    level_db: float
    """The frame's 300..3000 Hz level, dB of full scale."""
    viseme: str
    """The nearest viseme letter (``sender.visemes.VISEMES``)."""


class VoiceAnalyser:
    """Causal voice -> mouth for one stream of samples at ``sample_rate``."""

    def __init__(self, sample_rate: int, config: VoiceConfig | None = None) -> None:
        self.config = config or VoiceConfig()
        if not (sample_rate >= 8000 and math.isfinite(self.config.fps) and self.config.fps > 0):
            raise VoiceError(f"voice analysis needs >= 8000 samples/s, got {sample_rate}")
        self.sample_rate = int(sample_rate)
        self._window = max(64, int(round(self.config.window_s * sample_rate)))
        self._history = np.zeros(self._window, dtype=np.float64)
        self._received = 0
        self._next_frame = 0
        self._taper = np.hanning(self._window)
        freqs = np.fft.rfftfreq(self._window, 1.0 / sample_rate)
        self._speech_band = (freqs >= 300) & (freqs < 3000)
        self._width_band = (freqs >= 800) & (freqs < 3000)
        self._hiss_band = (freqs >= 3500) & (freqs < min(8000, sample_rate / 2))
        self._width_freqs = freqs[self._width_band]
        self._floor_db = self.config.absolute_floor_db
        self._peak_db = self.config.absolute_floor_db + self.config.range_db
        self._centroid_mean = 1600.0
        self._state = np.array(self.config.closed, dtype=np.float64)
        self._opening = 0.0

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
        power = np.abs(np.fft.rfft(self._history * self._taper)) ** 2 / self._window
        speech = float(power[self._speech_band].sum())
        hiss = float(power[self._hiss_band].sum())
        level_db = 10.0 * math.log10(speech + 1e-12)
        opening = self._opening_of(level_db, hiss / (speech + hiss + 1e-12))
        spread = self._spread_of(power[self._width_band], opening)
        target = self._lips(opening, spread)
        self._smooth(target, opening)
        mouth = (float(self._state[0]), float(self._state[1]), float(self._state[2]))
        return MouthFrame(
            index, index / self.config.fps, mouth, self._opening, level_db, _nearest(mouth)
        )

    def _opening_of(self, level_db: float, hiss_share: float) -> float:
        """0..1 from the level between the adaptive floor and peak."""
        c = self.config
        dt = 1.0 / c.fps
        level = max(level_db, c.absolute_floor_db)
        self._floor_db = min(level, self._floor_db + c.floor_rise_db_s * dt)
        self._peak_db = max(level, self._peak_db - c.peak_fall_db_s * dt)
        self._peak_db = max(self._peak_db, self._floor_db + c.gate_db + 12.0)
        low = self._floor_db + c.gate_db
        x = (level - low) / (self._peak_db - low)
        opening = min(max(x, 0.0), 1.0) ** 0.8
        return opening * (1.0 - 0.6 * max(0.0, hiss_share - 0.3) / 0.7)

    def _spread_of(self, band: FloatArray, opening: float) -> float:
        """-1 (rounded) .. 1 (spread) from the 800..3000 Hz centroid vs its running mean."""
        total = float(band.sum())
        if total <= 0 or opening <= 0.05:
            return 0.0
        centroid = float((band * self._width_freqs).sum() / total)
        self._centroid_mean += 0.02 * (centroid - self._centroid_mean)
        return math.tanh((centroid - self._centroid_mean) / 350.0)

    def _lips(self, opening: float, spread: float) -> FloatArray:
        c = self.config
        width, upper, lower = c.closed
        return np.array(
            [
                width + 0.5 * c.width_swing * spread * min(1.0, 2.0 * opening),
                upper + c.open_upper * opening,
                lower + c.open_lower * opening,
            ]
        )

    def _smooth(self, target: FloatArray, opening: float) -> None:
        c = self.config
        dt = 1.0 / c.fps
        tau = c.attack_s if opening >= self._opening else c.release_s
        alpha = 1.0 - math.exp(-dt / tau)
        self._state += alpha * (target - self._state)
        self._opening += alpha * (opening - self._opening)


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


def face_parameters(
    mouth: npt.ArrayLike, eyelids: npt.ArrayLike | None = None
) -> FloatArray:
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
