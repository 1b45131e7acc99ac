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

A blink closes both eyes: both shut when one eye's evidence is below ``-shut_below`` and
the other's below ``-pair_below``, and both stay shut while each eye's is below
``-open_above``; once either reopens, both do. One eye alone (a wink) is shut only while
its evidence is below ``-wink_below``, and it starts only where the measured lid gap
itself shows the lids met (at most ``wink_gap`` of the usual gap): one unusual eye is more
often a glasses reflection, a squint or a strand of hair than a wink, and without the other
eye's agreement the lids must say so (a wink squeezes the lids shut; a reflection across
the lens or a squint leaves the lid edges apart).

A closure starts fast: the lids of a blink fall in 2-3 frames (75-100 ms), a deliberate
closure or a wink not much slower, while a smile's squint or a look down with lowered lids
narrows the eye over many frames (and the calibration may even start during one). So an
eye may only start to shut after a fall: its evidence fell by at least ``onset_drop``
within ``onset_frames`` frames (against the highest of them; frames at about 30 a second),
that many frames ago at most (the two eyes of one blink cross their thresholds a frame or
two apart); for a blink, each eye its own fall. The earlier frames' cues are judged with
this frame's statistics, so a blink in the first frames the calibration has them is seen
too. A frame the tracker lost hides the course: no fall is seen across it, and it
reopens a shut eye. Once shut, an eye stays shut as above, however slowly it reopens.
A closure is a change from an open eye: an eye may only start to shut if the tracker saw
it look open at most ``seen_within`` frames before (``looks_open``; the few frames of the
lids' fall itself do not look open). Glare across the lenses of a face turned away, or a
pupil slipped onto a glasses rim, leaves an eye unseen for longer, and the fall of its
cues then measures the reflection or the rim, not the lids (issue 16, d12 174-175).

While shut, an eye's lid gap is set near zero (``shut_gap`` of the usual gap); while
open, it is kept at least ``open_floor`` of the usual gap (a noisy lid measurement
narrows the cartoon, it does not close it: closing is the calibration's decision). Frames
whose evidence is below ``-learn_above`` do not teach the calibration.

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
    pair_below: float = 3.0  # ... and the other eye's is below minus this (a blink)
    wink_below: float = 6.0  # ... or its own is below minus this (a wink) ...
    wink_gap: float = 0.5  # ... with a measured lid gap at most this of the usual one
    open_above: float = 1.8  # a shut eye reopens above minus this evidence
    onset_frames: int = 3  # a closure starts only with a fall of the evidence within ...
    onset_drop: float = 3.0  # ... this many frames by at least this much (each eye shutting)
    seen_within: int = 6  # ... and only an eye that looked open this many frames ago at most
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
    _teach: bool = True  # this frame teaches the calibration (set by ``evidence``)
    # the last ``onset_frames`` frames' cues (None: not seen), judged for a fall with the
    # current statistics, so a fall is seen from the first frame the statistics exist
    _recent: deque[npt.NDArray[np.float64] | None] = field(init=False)
    _since_fall: int = 1 << 30  # frames since the evidence last fell fast
    _since_open: int = 0  # frames since the tracker last saw this eye look open

    def __post_init__(self) -> None:
        self._cues = deque(maxlen=self.rule.window)
        self._gaps = deque(maxlen=self.rule.window)
        self._recent = deque(maxlen=max(self.rule.onset_frames, 1))

    def frame_lost(self) -> None:
        """A frame passed unseen (the face not tracked): the evidence's recent course is
        unknown, so no fall can be seen until it is known again, and whether the eye is
        still shut is unknown: it counts as open until a fall shuts it again."""
        self._recent.clear()
        self._since_fall = 1 << 30
        self._since_open += 1
        self.shut = False

    @property
    def falling(self) -> bool:
        """The evidence fell by at least ``onset_drop`` within ``onset_frames`` frames,
        that many frames ago at most, in an eye the tracker saw look open at most
        ``seen_within`` frames before (a closure is a change from an open eye: the cues of
        an eye whose pupil has been lost for a while measure a glasses rim or a reflection,
        and their fall is no lid's)."""
        return (
            self._since_fall <= self.rule.onset_frames and self._since_open <= self.rule.seen_within
        )

    def evidence(self, cues: Cues, looks_open: bool = True) -> float:
        """How unlike its usual open look the eye is now (mean clipped robust z-score of
        the cues; 0 before ``min_samples`` frames); the frame teaches the calibration
        unless it is clearly unusual, or the tracker's own eye model says the eye does not
        look open (``looks_open`` False: a blink or a wink while the calibration is still
        learning must not become this eye's usual look)."""
        rule = self.rule
        values = np.asarray(cues, dtype=np.float64)
        self._teach = False
        self._since_open = 0 if looks_open else self._since_open + 1
        if not np.isfinite(values).all():
            self._since_fall += 1
            self._recent.append(None)
            return 0.0
        score = 0.0
        stats = self._current_stats()
        fell = False
        if stats is not None:
            median, spread, _ = stats
            score = float(np.clip((values - median) / spread, *rule.clip).mean())
            earlier = [c for c in self._recent if c is not None]
            if earlier:
                before = np.clip((np.asarray(earlier) - median) / spread, *rule.clip).mean(axis=1)
                fell = float(before.max()) - score >= rule.onset_drop
        self._since_fall = 0 if fell else self._since_fall + 1
        self._recent.append(values)
        self._teach = looks_open and score > -rule.learn_above
        if self._teach:
            self._cues.append(values)
        return score

    def lid_gap(self, gap: float) -> float:
        """The lid gap to show for a measured ``gap`` (same unit), after ``shut`` is set."""
        rule = self.rule
        usual = self._usual_gap(gap)
        if self.shut:
            return rule.shut_gap * usual
        if self._teach:
            self._gaps.append(gap)
        return max(gap, rule.open_floor * usual)

    def _usual_gap(self, gap: float) -> float:
        """This eye's usual open lid gap (``gap`` itself before any is known)."""
        if self._stats is not None:
            return self._stats[2]
        return float(np.median(self._gaps)) if self._gaps else gap  # still learning

    def lids_met(self, gap: float) -> bool:
        """The measured ``gap`` is at most ``wink_gap`` of the usual open gap."""
        return gap <= self.rule.wink_gap * self._usual_gap(gap)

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

    def update(
        self, left: Cues, right: Cues, looks_open: tuple[bool, bool] = (True, True)
    ) -> tuple[float, float]:
        """This frame's cues of each eye (the lid gap third): the lid gaps to show, same
        unit as the measured ones; ``left.shut``/``right.shut`` say which eyes are shut.
        ``looks_open``: (left, right) whether the frame may teach that eye's calibration
        (``EyeCalibration.evidence``)."""
        evidence_left = self.left.evidence(left, looks_open[0])
        evidence_right = self.right.evidence(right, looks_open[1])
        self._decide(evidence_left, evidence_right, (left[2], right[2]))
        return self.left.lid_gap(left[2]), self.right.lid_gap(right[2])

    def _decide(self, left: float, right: float, gaps: tuple[float, float]) -> None:
        """Which eyes are shut, from each eye's evidence: a blink (both eyes fell fast)
        shuts and reopens both eyes together; an eye shut on its own (a wink) needs wink
        evidence, a fast fall and lids that met."""
        rule = self.rule
        blink_starts = (
            self.left.falling
            and self.right.falling
            and (
                (left < -rule.shut_below and right < -rule.pair_below)
                or (right < -rule.shut_below and left < -rule.pair_below)
            )
        )
        still_left = self.left.shut and left < -rule.open_above
        still_right = self.right.shut and right < -rule.open_above
        blink = blink_starts or (still_left and still_right)
        self.left.shut = blink or self._wink(self.left, left, gaps[0])
        self.right.shut = blink or self._wink(self.right, right, gaps[1])

    def _wink(self, eye: EyeCalibration, evidence: float, gap: float) -> bool:
        """One eye shut on its own: wink evidence, and it was shut already or it fell fast
        and its measured lids met (``wink_gap``)."""
        if evidence >= -self.rule.wink_below:
            return False
        return eye.shut or (eye.falling and eye.lids_met(gap))

    def frame_lost(self) -> None:
        """The face was not tracked in a frame (``EyeCalibration.frame_lost``)."""
        self.left.frame_lost()
        self.right.frame_lost()
