"""Eyelids with the full range (issue 16): a per-eye running calibration that shuts the lids.

The measured lid gap of a closed eye often stays near its open value (a lash line, make-up
or a shadow looks like an opening to the luminance threshold), so the cartoon's eyes
never shut. Here each eye keeps the recent distribution of several cues of its own open
look, like OpenSeeFace's running median with its spread: the template match, the iris
response, the lid gap and the texture across the eye (``EyeResult.texture``). Each cue is
scored as a robust z-score against its running median (median absolute deviation, at
least ``min_spread`` of the median), clipped, and the scores are averaged: the eye's
``evidence`` (about 0 when it looks as usual, well below 0 when shut). A cue that is
noisy for this user counts for less by itself, since its spread is larger.

An eye shuts when its evidence is below ``-shut_below`` and the mean of both eyes' is
below ``-pair_below`` (a blink closes both eyes; a wink must be clearer: ``-wink_below``
on its own), and reopens once its evidence is above ``-open_above``. While shut its lid
gap is set near zero (``shut_gap`` of the usual gap); while open, it is kept at least
``open_floor`` of the usual gap (a noisy lid measurement narrows the cartoon, it does not
close it: closing is the calibration's decision). Frames whose evidence is below
``-learn_above`` do not teach the calibration.

This file knows the eyes' cues over time; it knows nothing about pixels.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

MAD_TO_SIGMA = 1.4826  # a normal distribution's standard deviation per median absolute deviation
Cues = tuple[float, float, float, float]  # template score, iris response, lid gap, texture


@dataclass(frozen=True, slots=True)
class LidRule:
    """The calibration's settings."""

    window: int = 150  # frames the running medians and spreads are taken over
    min_samples: int = 30  # before this many, the eye is taken to be open
    refresh: int = 5  # the medians and spreads are recomputed every this many frames
    min_spread: float = 0.03  # least spread of a cue, fraction of its median
    clip: tuple[float, float] = (-8.0, 3.0)  # range of one cue's z-score
    learn_above: float = 2.0  # frames with evidence below minus this do not teach
    shut_below: float = 3.0  # an eye shuts below minus this evidence ...
    pair_below: float = 2.5  # ... when both eyes' mean evidence is below minus this
    wink_below: float = 6.0  # ... or its own is below minus this (a wink)
    open_above: float = 1.8  # a shut eye reopens above minus this evidence
    shut_gap: float = 0.05  # lid gap while shut, fraction of the usual gap
    open_floor: float = 0.5  # least lid gap while open, fraction of the usual gap


@dataclass(slots=True)
class EyeCalibration:
    """One eye's running calibration of its open look and its open lid gap."""

    rule: LidRule = field(default_factory=LidRule)
    shut: bool = False
    _cues: deque[npt.NDArray[np.float64]] = field(init=False)
    _gaps: deque[float] = field(init=False)
    _stats: tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], float] | None = None
    _age: int = 0  # frames since ``_stats`` were computed

    def __post_init__(self) -> None:
        self._cues = deque(maxlen=self.rule.window)
        self._gaps = deque(maxlen=self.rule.window)

    def evidence(self, cues: Cues) -> float:
        """How unlike its usual open look the eye is now (mean clipped robust z-score of
        the cues; 0 before ``min_samples`` frames); the frame teaches the calibration
        unless it is clearly unusual."""
        rule = self.rule
        values = np.asarray(cues, dtype=np.float64)
        if not np.isfinite(values).all():
            return 0.0
        score = 0.0
        stats = self._current_stats()
        if stats is not None:
            median, spread, _ = stats
            score = float(np.clip((values - median) / spread, *rule.clip).mean())
        if score > -rule.learn_above:
            self._cues.append(values)
        return score

    def lid_gap(self, gap: float) -> float:
        """The lid gap to show for a measured ``gap`` (same unit), after ``shut`` is set."""
        rule = self.rule
        stats = self._stats
        if stats is not None:
            usual = stats[2]
        else:  # still learning: the few gaps so far
            usual = float(np.median(self._gaps)) if self._gaps else gap
        if self.shut:
            return rule.shut_gap * usual
        self._gaps.append(gap)
        return max(gap, rule.open_floor * usual)

    def _current_stats(
        self,
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], float] | None:
        """(cue medians, cue spreads, usual lid gap), recomputed every ``refresh`` frames;
        None before ``min_samples`` frames have taught the calibration."""
        rule = self.rule
        self._age += 1
        if len(self._cues) < rule.min_samples:
            self._stats = None
        elif self._stats is None or self._age >= rule.refresh:
            history = np.asarray(self._cues)
            median = np.median(history, axis=0)
            mad = np.median(np.abs(history - median), axis=0)
            spread = np.maximum(MAD_TO_SIGMA * mad, rule.min_spread * np.abs(median) + 1e-6)
            usual = float(np.median(self._gaps)) if self._gaps else float(median[2])
            self._stats, self._age = (median, spread, usual), 0
        return self._stats


@dataclass(slots=True)
class LidCalibration:
    """Both eyes' calibrations; ``update`` once per tracked frame."""

    rule: LidRule = field(default_factory=LidRule)
    left: EyeCalibration = field(init=False)
    right: EyeCalibration = field(init=False)

    def __post_init__(self) -> None:
        self.left = EyeCalibration(self.rule)
        self.right = EyeCalibration(self.rule)

    def update(self, left: Cues, right: Cues) -> tuple[float, float]:
        """This frame's cues of each eye (the lid gap third): the lid gaps to show, same
        unit as the measured ones; ``left.shut``/``right.shut`` say which eyes are shut."""
        evidence_left, evidence_right = self.left.evidence(left), self.right.evidence(right)
        self._decide(self.left, evidence_left, evidence_right)
        self._decide(self.right, evidence_right, evidence_left)
        return self.left.lid_gap(left[2]), self.right.lid_gap(right[2])

    def _decide(self, eye: EyeCalibration, own: float, other: float) -> None:
        rule = self.rule
        if eye.shut:
            eye.shut = own < -rule.open_above
            return
        blink = own < -rule.shut_below and (own + other) / 2.0 < -rule.pair_below
        eye.shut = blink or own < -rule.wink_below
