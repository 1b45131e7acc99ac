"""The running lid calibration (sender/_track_lids.py) and its use by the tracker."""

from __future__ import annotations

import numpy as np

from inkface.sender._track_lids import Cues, LidCalibration, LidRule
from inkface.sender.tracker import TrackerConfig

OPEN: Cues = (0.9, 20.0, 0.1, 6.0)  # template score, iris response, lid gap (IPD), texture
SHUT: Cues = (0.6, 5.0, 0.09, 3.0)  # the measured lid gap barely narrows


def _jitter(cues: Cues, rng: np.random.Generator) -> Cues:
    a, b, c, d = (v * (1.0 + 0.01 * rng.standard_normal()) for v in cues)
    return (a, b, c, d)


def _calibrated(frames: int = 60) -> LidCalibration:
    lids = LidCalibration()
    rng = np.random.default_rng(0)
    for _ in range(frames):
        gaps = lids.update(_jitter(OPEN, rng), _jitter(OPEN, rng))
        assert not (lids.left.shut or lids.right.shut)
        assert min(gaps) >= 0.05
    return lids


def test_a_blink_shuts_both_lids_near_zero_and_they_reopen() -> None:
    lids = _calibrated()
    gaps = lids.update(SHUT, SHUT)
    assert lids.left.shut and lids.right.shut
    assert max(gaps) < 0.1 * OPEN[2]
    gaps = lids.update(OPEN, OPEN)
    assert not (lids.left.shut or lids.right.shut)
    assert gaps == (OPEN[2], OPEN[2])


def test_one_eye_a_little_unusual_stays_open_a_clear_wink_shuts() -> None:
    lids = _calibrated()
    slightly = (0.8, 15.0, 0.095, 5.0)
    lids.update(slightly, OPEN)
    assert not lids.left.shut
    wink = (0.3, 1.0, 0.03, 1.0)
    lids.update(wink, OPEN)
    assert lids.left.shut and not lids.right.shut


def test_nothing_shuts_before_the_calibration_has_enough_frames() -> None:
    lids = LidCalibration(LidRule(min_samples=30))
    for _ in range(5):
        lids.update(OPEN, OPEN)
    lids.update(SHUT, SHUT)
    assert not (lids.left.shut or lids.right.shut)


def test_an_open_eye_is_never_shown_below_the_floor() -> None:
    lids = _calibrated()
    noisy = (0.9, 20.0, 0.01, 6.0)  # the lid measurement collapsed, the eye looks open
    gap_left, _ = lids.update(noisy, OPEN)
    assert not lids.left.shut
    assert gap_left >= 0.5 * OPEN[2] * 0.95


def test_shut_lids_is_on_by_default() -> None:
    assert TrackerConfig().shut_lids is True
