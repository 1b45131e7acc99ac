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


def test_one_unusual_eye_alone_is_not_shut_unless_it_is_a_clear_wink() -> None:
    lids = _calibrated()
    unusual = (0.8, 17.6, 0.088, 5.3)  # about 4 spreads below the usual look
    a_little = (0.86, 19.1, 0.0955, 5.73)  # about 1.5
    for _ in range(3):
        lids.update(unusual, a_little)  # a glint, a squint: one eye only
        assert not (lids.left.shut or lids.right.shut)
    lids = _calibrated()
    lids.update(unusual, unusual)  # both eyes at once: a blink
    assert lids.left.shut and lids.right.shut


def test_a_blink_reopens_both_eyes_together() -> None:
    lids = _calibrated()
    lids.update(SHUT, SHUT)
    assert lids.left.shut and lids.right.shut
    lingering = (0.8, 15.0, 0.095, 5.0)  # the right eye still a little unusual
    lids.update(OPEN, lingering)
    assert not (lids.left.shut or lids.right.shut)


def test_frames_that_do_not_look_open_do_not_teach_the_calibration() -> None:
    """A wink or long closure while the calibration is still learning must not become the
    eye's usual look: with those frames marked, a later closure still shuts the eye."""
    lids = LidCalibration()
    rng = np.random.default_rng(1)
    for i in range(80):
        closing = 10 <= i < 40  # the left eye shut for a second early on
        left = _jitter(SHUT if closing else OPEN, rng)
        lids.update(left, _jitter(OPEN, rng), (not closing, True))
    lids.update(SHUT, SHUT)
    assert lids.left.shut and lids.right.shut


def _between(a: Cues, b: Cues, t: float) -> Cues:
    w, x, y, z = ((1.0 - t) * u + t * v for u, v in zip(a, b, strict=True))
    return (w, x, y, z)


def test_a_slow_narrowing_of_both_eyes_is_not_a_blink() -> None:
    """A smile's squint or a look down narrows both eyes over many frames: no fall, no
    closure, however unusual the eyes end up looking."""
    lids = _calibrated()
    for i in range(1, 16):
        lids.update(_between(OPEN, SHUT, i / 15), _between(OPEN, SHUT, i / 15))
        assert not (lids.left.shut or lids.right.shut)


def test_the_eyes_of_one_blink_may_cross_a_frame_or_two_apart() -> None:
    lids = _calibrated()
    lids.update(SHUT, _between(OPEN, SHUT, 0.1))
    assert not lids.left.shut
    lids.update(SHUT, _between(OPEN, SHUT, 0.15))
    assert not lids.left.shut
    lids.update(SHUT, SHUT)
    assert lids.left.shut and lids.right.shut


def test_one_eye_unusual_with_its_lids_apart_is_no_wink() -> None:
    """A reflection across one lens: the eye looks very unlike itself, but its measured
    lid gap stays most of the usual one; a wink's lids meet."""
    lids = _calibrated()
    reflection = (0.3, 1.0, 0.08, 1.0)
    for _ in range(5):
        lids.update(reflection, OPEN)
        assert not lids.left.shut


def test_a_frame_the_tracker_lost_reopens_a_shut_eye_until_the_next_fall() -> None:
    lids = _calibrated()
    lids.update(SHUT, SHUT)
    assert lids.left.shut and lids.right.shut
    lids.frame_lost()
    lids.update(SHUT, SHUT)  # no fall seen since the lost frame
    assert not (lids.left.shut or lids.right.shut)
    for _ in range(3):
        lids.update(OPEN, OPEN)
    lids.update(SHUT, SHUT)
    assert lids.left.shut and lids.right.shut


def test_a_blink_as_the_calibration_gets_its_statistics_is_seen() -> None:
    """The frames before the statistics exist are judged with the first ones: a blink in
    the very first calibrated frame still shows its fall."""
    lids = LidCalibration(LidRule(min_samples=30))
    rng = np.random.default_rng(2)
    for _ in range(29):
        lids.update(_jitter(OPEN, rng), _jitter(OPEN, rng))
    lids.update(OPEN, OPEN)  # the 30th teaching frame: the statistics exist from the next
    lids.update(SHUT, SHUT)
    assert lids.left.shut and lids.right.shut


def test_no_closure_starts_in_an_eye_the_tracker_has_not_seen_open_for_a_while() -> None:
    """Glare on the lenses, a head turned away: the pupil has been lost for some frames
    and the cues measure a rim or a reflection; their fall is no blink (issue 16, d12)."""
    lids = _calibrated()
    for _ in range(LidRule().seen_within + 2):
        lids.update(OPEN, OPEN, (False, True))  # the left pupil lost, nothing unusual yet
    lids.update(SHUT, SHUT, (False, False))
    assert not (lids.left.shut or lids.right.shut)
    for _ in range(3):  # seen open again: the next blink shuts both eyes
        lids.update(OPEN, OPEN)
    lids.update(SHUT, SHUT, (False, False))
    assert lids.left.shut and lids.right.shut


def test_a_blink_whose_first_frames_do_not_look_open_still_shuts() -> None:
    """The lids of a blink fall over 2-3 frames in which the eye already does not look
    open: those frames do not count as the eye being lost."""
    lids = _calibrated()
    falling = _between(OPEN, SHUT, 0.4)
    lids.update(falling, falling, (False, False))
    lids.update(SHUT, SHUT, (False, False))
    assert lids.left.shut and lids.right.shut
