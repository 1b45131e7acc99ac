"""Phonemes -> visemes -> mouth parameters, with coarticulation (smooth, not steps).

This file knows which mouth shape each espeak-ng phoneme makes and how neighbouring
shapes blend; it knows nothing about audio, synthesis or files (``sender.speech`` gives
the timed phones, ``sender.voice`` estimates the mouth from sound).

Visemes are Rhubarb Lip Sync's mouth classes (A..H and X, after Preston Blair), each with
a target (mouth width, upper lip, lower lip) in IPD, the units of the ten parameters,
placed among the bundled art sets' mouth drawings (neutral 0.82/0.10/0.15, open
0.80/0.14/0.45, wide 0.94/0.19/0.70, "o" 0.52/0.20/0.42).

Coarticulation is Cohen & Massaro's dominance model (1993): every phone pulls the mouth
toward its viseme's target with a dominance that is full inside the phone and decays
exponentially (time constant ``Viseme.reach_s``) before and after it; the mouth at time t is the
dominance-weighted mean of all targets. A bilabial (m, b, p) dominates strongly, so the
lips really close even between two open vowels; tongue consonants (t, k, n, h...) dominate
weakly and take their shape from the vowels around them, as real lips do. Diphthongs
(``aI``, ``oU``...) glide: two targets, each for half the phone.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final, Protocol

import numpy as np
import numpy.typing as npt

__all__ = [
    "PHONEME_VISEMES",
    "VISEMES",
    "TimedPhone",
    "Viseme",
    "mouth_track",
    "opening",
    "viseme_of",
    "viseme_track",
]

FloatArray = npt.NDArray[np.float64]


class TimedPhone(Protocol):
    """A phone with its time span (``sender.speech.Phone`` is one)."""

    @property
    def name(self) -> str: ...
    @property
    def start_s(self) -> float: ...
    @property
    def end_s(self) -> float: ...


@dataclass(frozen=True, slots=True)
class Viseme:
    """One mouth class and its target shape."""

    name: str
    """Rhubarb's letter: A..H, X."""
    looks: str
    """What the mouth does, in words."""
    width: float
    """Mouth width, IPD."""
    upper: float
    """Upper lip above the mouth centre, IPD."""
    lower: float
    """Lower lip below the mouth centre, IPD."""
    dominance: float
    """How hard the phone holds its shape against its neighbours (1 = a vowel)."""
    reach_s: float
    """How far (time constant, seconds) that hold reaches before and after the phone: a
    strong, quick closure (m, b, p) reaches little, a vowel colours its neighbours."""


VISEMES: Final[dict[str, Viseme]] = {
    v.name: v
    for v in (
        Viseme("X", "rest: lips together, relaxed (silence)", 0.82, 0.10, 0.12, 1.0, 0.015),
        Viseme("A", "closed: lips pressed (m, b, p)", 0.80, 0.09, 0.05, 6.0, 0.006),
        Viseme("B", "teeth: near closed, teeth together (ee, t, s)", 0.90, 0.12, 0.22, 0.3, 0.008),
        Viseme("C", "open: mid open (e, eh, a in cat)", 0.92, 0.15, 0.42, 1.0, 0.012),
        Viseme("D", "wide: wide open (aa, ah, the a of I)", 0.92, 0.18, 0.62, 1.0, 0.012),
        Viseme("E", "round: slightly rounded, open (aw, er, o)", 0.66, 0.17, 0.40, 1.0, 0.012),
        Viseme("F", "pucker: lips rounded, small (oo, w)", 0.52, 0.15, 0.24, 1.5, 0.015),
        Viseme("G", "lip on teeth: lower lip to upper teeth (f, v)", 0.84, 0.12, 0.09, 3.0, 0.006),
        Viseme("H", "tongue: open, tongue up (l, th)", 0.88, 0.14, 0.32, 0.6, 0.008),
    )
}  # fmt: skip
"""The mouth classes, by letter."""

PHONEME_VISEMES: Final[dict[str, str]] = {
    # silence and pauses
    "_": "X", "_:": "X", "_!": "X", "_|": "X", "?": "X",
    # bilabials close the lips
    "m": "A", "b": "A", "p": "A",
    # labiodentals
    "f": "G", "v": "G",
    # tongue, teeth
    "T": "H", "D": "H", "l": "H", "@L": "H",
    # other consonants: teeth nearly together, shape borrowed from the vowels
    "t": "B", "d": "B", "n": "B", "s": "B", "z": "B", "k": "B", "g": "B", "N": "B",
    "h": "B", "j": "B", "r": "B", "r-": "B", "t#": "B", "x": "B", "C": "B", "c": "B",
    # post-alveolars push the lips forward
    "S": "E", "Z": "E", "tS": "E", "dZ": "E",
    "w": "F",
    # spread vowels
    "i": "B", "i:": "B", "I": "B", "I#": "B", "I2": "B", "y": "F", "y:": "F",
    # mid vowels
    "e": "C", "E": "C", "e:": "C", "E:": "C", "@": "C", "@2": "C", "@5": "C", "3": "C",
    "a#": "C", "e@": "C", "i@": "C", "i@3": "C", "V": "C",
    # open vowels
    "a": "D", "a:": "D", "A:": "D", "A@": "D", "aa": "D", "A": "D",
    # rounded vowels
    "0": "E", "O": "E", "O:": "E", "O@": "E", "o@": "E", "3:": "E", "o": "E", "o:": "E",
    "u:": "F", "U": "F", "u": "F", "U@": "F",
}  # fmt: skip
"""espeak-ng mnemonic (the ``espeak-ng -x`` alphabet, English and the common rest) ->
viseme letter. Diphthongs are in ``DIPHTHONGS``; anything else is "B"."""

DIPHTHONGS: Final[dict[str, tuple[str, str]]] = {
    "aI": ("D", "B"), "aU": ("D", "F"), "eI": ("C", "B"), "oU": ("E", "F"),
    "OI": ("E", "B"), "aI@": ("D", "C"), "aU@": ("D", "C"), "@U": ("C", "F"),
}  # fmt: skip
"""Gliding vowels: (first half, second half)."""

SMOOTH_S: Final = 0.015
"""A last Gaussian smoothing of the trajectory (standard deviation, seconds)."""
_GRID_HZ: Final = 1000


def viseme_of(phoneme: str) -> tuple[str, ...]:
    """The viseme letters of one espeak-ng phoneme (two for a diphthong)."""
    name = phoneme.strip().lstrip("',%=")
    if name in DIPHTHONGS:
        return DIPHTHONGS[name]
    if name in PHONEME_VISEMES:
        return (PHONEME_VISEMES[name],)
    base = name.rstrip("0123456789#/;")  # espeak-ng variants: l/2, @2, t#, r-...
    if base in DIPHTHONGS:
        return DIPHTHONGS[base]
    return (PHONEME_VISEMES.get(base, "B"),)


def _segments(phones: Sequence[TimedPhone]) -> list[tuple[float, float, Viseme]]:
    """(start, end, viseme) for each phone, a diphthong split in two halves."""
    segments = []
    for phone in phones:
        if phone.name.startswith("("):  # a language switch marker, not a sound
            continue
        letters = viseme_of(phone.name)
        step = (phone.end_s - phone.start_s) / len(letters)
        for index, letter in enumerate(letters):
            start = phone.start_s + index * step
            segments.append((start, start + step, VISEMES[letter]))
    return segments


def _trajectory(phones: Sequence[TimedPhone], grid: FloatArray) -> FloatArray:
    """(len(grid), 3) width, upper, lower at the grid's times (the dominance blend)."""
    rest = VISEMES["X"]
    total = np.full(len(grid), 1e-6)  # a whisper of rest where nothing is said
    shape = total[:, None] * np.array([rest.width, rest.upper, rest.lower])
    for start, end, viseme in _segments(phones):
        outside = np.maximum(start - grid, 0.0) + np.maximum(grid - end, 0.0)
        weight = viseme.dominance * np.exp(-outside / viseme.reach_s)
        total += weight
        shape += weight[:, None] * np.array([viseme.width, viseme.upper, viseme.lower])
    return np.asarray(shape / total[:, None], dtype=np.float64)


def _gaussian_smooth(values: FloatArray, sigma_samples: float) -> FloatArray:
    radius = max(1, int(3 * sigma_samples))
    kernel = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma_samples) ** 2)
    kernel /= kernel.sum()
    padded = np.pad(values, ((radius, radius), (0, 0)), mode="edge")
    return np.stack(
        [np.convolve(padded[:, c], kernel, mode="valid") for c in range(values.shape[1])], axis=1
    )


def mouth_track(phones: Sequence[TimedPhone], fps: float, frames: int) -> FloatArray:
    """(frames, 3) mouth width, upper lip, lower lip (IPD) for frames at ``k / fps``.

    Each frame holds the mean of the trajectory over its own interval
    ``[k / fps, (k + 1) / fps)``: what the eye sees while it is shown.
    """
    if frames <= 0:
        return np.zeros((0, 3))
    grid = np.arange(int(np.ceil(frames / fps * _GRID_HZ)) + 1) / _GRID_HZ
    fine = _gaussian_smooth(_trajectory(phones, grid), SMOOTH_S * _GRID_HZ)
    edges = np.round(np.arange(frames + 1) / fps * _GRID_HZ).astype(np.int64)
    sums = np.vstack([np.zeros((1, 3)), np.cumsum(fine, axis=0)])
    counts = np.maximum(edges[1:] - edges[:-1], 1)[:, None]
    means = (sums[np.minimum(edges[1:], len(fine))] - sums[edges[:-1]]) / counts
    return np.asarray(means, dtype=np.float64)


def viseme_track(phones: Sequence[TimedPhone], fps: float, frames: int) -> list[str]:
    """The viseme letter sounding at each frame's middle, ``(k + 0.5) / fps`` ("X" when
    nothing is)."""
    segments = _segments(phones)
    starts = np.array([start for start, _, _ in segments])
    letters = []
    for k in range(frames):
        t = (k + 0.5) / fps
        index = int(np.searchsorted(starts, t, side="right")) - 1
        inside = index >= 0 and t < segments[index][1]
        letters.append(segments[index][2].name if inside else "X")
    return letters


def opening(mouth: npt.ArrayLike) -> FloatArray:
    """(N,) lip opening, upper + lower (IPD), of (N, 3) width/upper/lower rows."""
    array = np.asarray(mouth, dtype=np.float64)
    return np.asarray(array[..., 1] + array[..., 2], dtype=np.float64)
